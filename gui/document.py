"""The GUI's document: the session, its loaded recordings, the selection and the undo stack.

Every edit goes through a command on :attr:`Document.undo_stack` (see :mod:`gui.commands`);
the commands call the ``apply_*`` methods here, which change the session and emit
:attr:`Document.changed` with the phoneme and channel they touched, so only the affected plots
redraw. An empty string means "all".
"""

from __future__ import annotations

import dataclasses
from collections.abc import Callable
from pathlib import Path
from typing import TYPE_CHECKING

from PySide6 import QtCore, QtGui

from core.conditioning import LowPass, conditioned
from core.label_edits import Tiers
from core.options import RefineOptions
from core.params import CHANNELS
from core.preset import Preset
from core.recording import Recording
from core.samples_cache import SamplesCache
from core.session import HistoryEntry, ParamBound, RecordingRef, Session
from core.speakers import with_speaker_rest

from .curves import channels_of, segments_of
from .proposal_edits import Edits, Key, edited_since

if TYPE_CHECKING:  # jax loads with core.refine: only when a refinement runs
    from core.refine import RefineResult

ALL = ""

class Document(QtCore.QObject):
    """The session being edited, as the widgets see it."""

    #: (phoneme, channel) whose values changed; "" = every phoneme / channel
    changed = QtCore.Signal(str, str)
    #: (phoneme, channel, name) whose bound or free flag changed
    boundChanged = QtCore.Signal(str, str, str)
    #: the selected phoneme / channel
    selectionChanged = QtCore.Signal(str, str)
    #: the list of recordings, the current one, the overlays or the alignment
    recordingsChanged = QtCore.Signal()
    #: a refinement proposal appeared or went away
    proposalChanged = QtCore.Signal()
    #: the refinement history changed
    historyChanged = QtCore.Signal()
    #: the session's refinement settings changed
    settingsChanged = QtCore.Signal()
    #: the session's file path changed (Save As, Open)
    pathChanged = QtCore.Signal()
    #: another session is about to replace this one (:meth:`reset`): stop what runs on it
    aboutToReset = QtCore.Signal()
    #: the time cursor moved (s, on the current recording's time axis)
    cursorMoved = QtCore.Signal(float)
    #: parameter editing was locked (a refinement runs) or unlocked
    lockChanged = QtCore.Signal(bool)
    #: the labels of the recording at this index changed (an edit, its preview, its undo)
    labelsChanged = QtCore.Signal(int)

    def __init__(self, session: Session,
                 pairs: list[tuple[RecordingRef, Recording]] | None = None,
                 parent: QtCore.QObject | None = None) -> None:
        super().__init__(parent)
        self.session = session
        self._loaded: dict[str, Recording] = {ref.id: rec for ref, rec in pairs or []}
        self.problems: list[str] = []
        self.current = 0
        self.overlays: set[int] = set()
        self.align_phone: int | None = None
        self.proposal: RefineResult | None = None
        self.proposal_preset: Preset | None = None
        #: the proposal the edits were last compared for, and the edited values
        self._edits: tuple[object, dict[Key, float]] = (None, {})
        self.undo_stack = QtGui.QUndoStack(self)
        #: the figures' samples of each recording and channel, computed again only where
        #: the model's inputs changed (the error tables and the Recordings table share it)
        self.samples = SamplesCache()
        self.phoneme = ""
        self.channel = ""
        self._cursor = 0.0
        self.locked = False
        #: the index of the recording whose labels :meth:`apply_labels` is telling the
        #: widgets of (None the rest of the time)
        self.relabelled: int | None = None
        #: the index of the recording whose labels :meth:`preview_labels` is showing (a
        #: boundary being dragged; None the rest of the time): what only the release needs
        #: may wait for it
        self.previewing: int | None = None
        self._reset_selection()

    # -- another session, in place ----------------------------------------------------
    def load(self, path: str | Path, *, as_path: Path | None = None) -> None:
        """Replace the session by a session file and its recordings.

        FormatError/UserError for a bad file, and then nothing has changed. ``as_path``: the
        file the session belongs to when ``path`` is its autosave (a recovery: the document
        starts modified)."""
        session = Session.load(path)
        pairs, problems = session.load_all()
        self.adopt(session, pairs, problems, as_path=as_path)

    def adopt(self, session: Session, pairs: list[tuple[RecordingRef, Recording]],
              problems: list[str], *, as_path: Path | None = None) -> None:
        """Edit a session read from a file, with its loaded recordings (:meth:`load`, once
        its recordings are read); ``as_path`` as there."""
        if as_path is not None:
            session.path = Path(as_path)
        self.reset(session, pairs, problems)
        if as_path is not None:
            self.undo_stack.resetClean()

    def reset(self, session: Session, pairs: list[tuple[RecordingRef, Recording]],
              problems: list[str] | None = None) -> None:
        """Edit ``session`` from now on: the same document, its undo history cleared."""
        self.aboutToReset.emit()
        self.session = session
        self._loaded = {ref.id: rec for ref, rec in pairs}
        self.problems = list(problems or [])
        self.current = 0
        self.overlays = set()
        self.align_phone = None
        self.proposal = None
        self.proposal_preset = None
        self.undo_stack.clear()
        self.phoneme = ""  # start on the recording's first phoneme, not the preset's first
        self._reset_selection()
        self.set_cursor(0.0)
        self.recordingsChanged.emit()
        self.changed.emit(ALL, ALL)
        self.selectionChanged.emit(self.phoneme, self.channel)
        self.proposalChanged.emit()
        self.historyChanged.emit()
        self.settingsChanged.emit()
        self.pathChanged.emit()

    # -- what the widgets read ---------------------------------------------------------
    @property
    def preset(self) -> Preset:
        return self.session.preset

    @property
    def path(self) -> Path | None:
        p = self.session.path
        return None if p is None else Path(p)

    @property
    def pairs(self) -> list[tuple[RecordingRef, Recording]]:
        """The loaded recordings with their session references, in the session's order
        (a recording that did not load is left out). The references are the session's own,
        found by their stable ids (saving elsewhere replaces them)."""
        return [(ref, self._loaded[ref.id]) for ref in self.session.recordings
                if ref.id in self._loaded]

    @property
    def recordings(self) -> list[Recording]:
        """The loaded recordings (without their references)."""
        return [rec for _, rec in self.pairs]

    @property
    def refs(self) -> list[RecordingRef]:
        """The loaded recordings' session references."""
        return [ref for ref, _ in self.pairs]

    @property
    def recording(self) -> Recording | None:
        pairs = self.pairs
        return pairs[self.current][1] if 0 <= self.current < len(pairs) else None

    def shown_recordings(self) -> list[int]:
        """Indexes drawn: the current one first, then the overlays."""
        if self.recording is None:
            return []
        return [self.current] + sorted(i for i in self.overlays if i != self.current
                                       and i < len(self.recordings))

    def channels(self) -> list[str]:
        shown = [self.recordings[i] for i in self.shown_recordings()]
        return channels_of(shown, list(CHANNELS))

    def phonemes(self) -> list[str]:
        """Model phonemes of the current recording in order of first appearance, then the
        preset's other entries."""
        out: list[str] = []
        rec = self.recording
        if rec is not None:
            for s in segments_of(rec):
                ph = self.preset.name_of(s.label)
                if ph not in out:
                    out.append(ph)
        out += [p for p in self.preset.phoneme_names() if p not in out]
        return out

    def fit_channels(self) -> list[str]:
        chans = list(self.session.fit_channels)
        return chans or [c for c in self.channels() if c == "LO"] or self.channels()[:1]

    def value(self, phoneme: str, channel: str, name: str) -> float:
        return self.preset.get(phoneme, channel, name)

    def bound(self, phoneme: str, channel: str, name: str) -> ParamBound:
        return self.session.bound(phoneme, channel, name)

    def history(self) -> list[HistoryEntry]:
        return list(self.session.history)

    # -- the time cursor and the editing lock ------------------------------------------
    @property
    def cursor_time(self) -> float:
        """The time cursor (s) on the current recording."""
        return self._cursor

    def set_cursor(self, t: float) -> None:
        """Move the cursor to ``t`` clamped into the current recording; emits
        :attr:`cursorMoved` only when it moves."""
        rec = self.recording
        lo, hi = (float(rec.t0), float(rec.end)) if rec is not None else (0.0, 0.0)
        t = min(max(float(t), lo), hi)
        if t != self._cursor:
            self._cursor = t
            self.cursorMoved.emit(t)

    def on_view_change(self, slot: Callable[[], object]) -> None:
        """Call ``slot()`` whenever what a parameter view shows may change: another phoneme
        or channel, other recordings, editing locked or unlocked."""
        self.selectionChanged.connect(lambda *_: slot())
        self.recordingsChanged.connect(slot)
        self.lockChanged.connect(lambda _on: slot())

    def set_locked(self, locked: bool) -> None:
        """Lock (a refinement runs on these values) or unlock parameter editing."""
        if locked != self.locked:
            self.locked = locked
            self.lockChanged.emit(locked)

    # -- selection ---------------------------------------------------------------------
    def _reset_selection(self) -> None:
        chans = self.channels()
        if self.channel not in chans:
            self.channel = "LO" if "LO" in chans else (chans[0] if chans else "LO")
        phon = [p for p in self.phonemes() if p != "#"] or self.phonemes()
        if self.phoneme not in phon:
            self.phoneme = phon[0] if phon else ""

    def select(self, phoneme: str | None = None, channel: str | None = None) -> None:
        ph = self.phoneme if phoneme is None else phoneme
        ch = self.channel if channel is None else channel
        if (ph, ch) != (self.phoneme, self.channel):
            self.phoneme, self.channel = ph, ch
            self.selectionChanged.emit(ph, ch)

    def apply_ref(self, index: int, role: str, fit_span: tuple[float, float] | None) -> None:
        """Set the role and the fit span of the recording at ``index`` (a new reference in
        the session, the same id)."""
        old = self.pairs[index][0]
        self.session.recordings[self._session_index(old)] = dataclasses.replace(
            old, role=role, fit_span=fit_span)
        self.recordingsChanged.emit()

    def apply_speaker(self, index: int, speaker: str | None) -> None:
        """Name the speaker of the recording at ``index`` (None: a speaker of its own). The
        recordings of the speaker it leaves and of the one it joins take their speaker's
        shared rest again at once, as when the session is opened again."""
        old = self.pairs[index][0]
        new = dataclasses.replace(old, speaker=speaker)
        self.session.recordings[self._session_index(old)] = new
        names = {old.speaker_name, new.speaker_name}
        own = [(ref, rec.with_rest(ref.rest_override)) for ref, rec in self.pairs
               if ref.speaker_name in names]
        for ref, rec in with_speaker_rest(own):
            self._loaded[ref.id] = rec
        self.recordingsChanged.emit()
        self.changed.emit(ALL, ALL)

    def apply_relink(self, refs: list[RecordingRef],
                     loaded: dict[str, Recording | None]) -> None:
        """Put references with new paths in place of those of their ids, and load (or, None:
        unload) the recordings of ``loaded``; the current recording stays selected, the
        overlays go (their rows moved)."""
        current = self.recording
        by_id = {r.id: r for r in refs}
        self.session.recordings[:] = [by_id.get(r.id, r) for r in self.session.recordings]
        for rid, rec in loaded.items():
            if rec is None:
                self._loaded.pop(rid, None)
            else:
                self._loaded[rid] = rec
        self.overlays = set()
        self.current = next((k for k, r in enumerate(self.recordings) if r is current), 0)
        self._reset_selection()
        self.recordingsChanged.emit()
        self.changed.emit(ALL, ALL)

    def apply_rate(self, index: int, rate: float | None) -> None:
        """Set the speech rate (phones/s; None = from the labels) the model takes for the
        recording at ``index``: in its session reference and in the loaded recording."""
        old, rec = self.pairs[index]
        self.session.recordings[self._session_index(old)] = dataclasses.replace(
            old, rate_override=rate)
        self._loaded[old.id] = dataclasses.replace(rec, rate_override=rate)
        self.recordingsChanged.emit()
        self.changed.emit(ALL, ALL)

    def preview_labels(self, index: int, tiers: Tiers) -> None:
        """Show the recording at ``index`` with the labels ``tiers`` (a boundary being
        dragged): its tiers and curves follow, the session is not changed yet;
        :attr:`previewing` is ``index`` meanwhile."""
        ref, rec = self.pairs[index]
        self._loaded[ref.id] = tiers.apply(rec)
        self.previewing = index
        try:
            self.labelsChanged.emit(index)
        finally:
            self.previewing = None

    def apply_labels(self, index: int, tiers: Tiers, stored: dict | None) -> None:
        """Give the recording at ``index`` the labels ``tiers``, stored in its session
        reference as ``stored`` (its ``edited_labels``; None: the label file's).

        :attr:`labelsChanged` comes first, then what every other widget follows
        (:attr:`recordingsChanged`, :attr:`changed`, :attr:`selectionChanged` if the
        selection had to change), with
        :attr:`relabelled` set to ``index`` meanwhile: the plots, drawn anew on the first,
        leave the others (one redraw for an edit, its undo and its redo)."""
        ref, rec = self.pairs[index]
        self._loaded[ref.id] = tiers.apply(rec)
        self.session.recordings[self._session_index(ref)] = dataclasses.replace(
            ref, edited_labels=stored)
        selected = (self.phoneme, self.channel)
        self._reset_selection()  # a phoneme renamed away
        self.relabelled = index
        try:
            self.labelsChanged.emit(index)
            self.recordingsChanged.emit()
            self.changed.emit(ALL, ALL)
            if (self.phoneme, self.channel) != selected:
                self.selectionChanged.emit(self.phoneme, self.channel)
        finally:
            self.relabelled = None

    def set_current(self, index: int) -> None:
        if index != self.current and 0 <= index < len(self.recordings):
            self.current = index
            self._reset_selection()
            self.set_cursor(self._cursor)
            self.recordingsChanged.emit()
            self.selectionChanged.emit(self.phoneme, self.channel)

    def set_overlay(self, index: int, on: bool) -> None:
        before = set(self.overlays)
        (self.overlays.add if on else self.overlays.discard)(index)
        if self.overlays != before:
            self.recordingsChanged.emit()

    def set_align_phone(self, index: int | None) -> None:
        if index != self.align_phone:
            self.align_phone = index
            self.recordingsChanged.emit()

    # -- changes: called by the undo commands only ------------------------------------
    def apply_param(self, phoneme: str, channel: str, name: str, value: float) -> None:
        self.preset.set(phoneme, channel, name, value)
        self.changed.emit(phoneme, channel)

    def apply_params(self, phoneme: str, channel: str, values: dict[str, float]) -> None:
        for name, v in values.items():
            self.preset.set(phoneme, channel, name, v)
        self.changed.emit(phoneme, channel)

    def apply_bound(self, phoneme: str, channel: str, name: str, bound: ParamBound) -> None:
        self.session.set_bound(phoneme, channel, name, bound)
        self.boundChanged.emit(phoneme, channel, name)

    def apply_variant(self, variant: str) -> None:
        self.preset.variant = variant
        self.changed.emit(ALL, ALL)

    def apply_preset(self, preset: Preset) -> None:
        """Replace the whole preset (import, accept a proposal, undo of those)."""
        self.session.preset = preset.copy()
        self._reset_selection()
        self.changed.emit(ALL, ALL)
        self.selectionChanged.emit(self.phoneme, self.channel)

    def apply_settings(self, settings: RefineOptions) -> None:
        """Replace the session's refinement settings (fit channels, λ, caps, ...)."""
        self.session.settings = dataclasses.replace(settings, channels=list(settings.channels))
        self.settingsChanged.emit()

    def decide(self, entry: HistoryEntry, accepted: bool, keep: Edits | None = None) -> None:
        """Accept or reject a refinement (:meth:`Session.accept` / :meth:`Session.reject`).
        ``keep``: what was edited after the proposal arrived, which an accept leaves as the
        user set it (the proposal's values everywhere else)."""
        if accepted:
            self.session.accept(entry)
            keep = keep or Edits()
            for (ph, ch, name), v in keep.values.items():
                self.preset.set(ph, ch, name, v)
            if keep.variant is not None:
                self.preset.variant = keep.variant
            self._reset_selection()
            self.changed.emit(ALL, ALL)
            self.selectionChanged.emit(self.phoneme, self.channel)
        else:
            self.session.reject(entry)
        self.historyChanged.emit()

    def apply_lowpass(self, lowpass: LowPass | None) -> None:
        """Filter every loaded recording with the session's new low-pass (None: raw again);
        check it first with :meth:`lowpass_problem` (a recording it cannot filter stays
        raw, with the reason among its warnings)."""
        self.session.lowpass = lowpass
        self._loaded = {k: conditioned(rec, lowpass)[0] for k, rec in self._loaded.items()}
        self.recordingsChanged.emit()
        self.changed.emit(ALL, ALL)

    def lowpass_problem(self, lowpass: LowPass | None) -> str:
        """Why ``lowpass`` cannot filter the loaded recordings ("" when it can): the cutoff
        and the first recording whose Nyquist frequency it is not below."""
        for ref, rec in self.pairs:
            try:
                if lowpass is not None:
                    lowpass.check(rec.rate)
            except ValueError as exc:
                return f"{ref.id}: {exc}"
        return ""

    def apply_history(self, entries: list[HistoryEntry]) -> None:
        self.session.history[:] = entries
        self.historyChanged.emit()

    def _session_index(self, ref: RecordingRef) -> int:
        """Where the reference with ``ref``'s id is in the session's list."""
        return next(k for k, r in enumerate(self.session.recordings) if r.id == ref.id)

    def insert_recording(self, index: int, ref: RecordingRef, recording: Recording) -> None:
        """Put a recording and its reference at ``index`` of the list (and before the
        reference now there in the session, or last)."""
        self.insert_recordings(index, [(ref, recording)])

    def insert_recordings(self, index: int,
                          pairs: list[tuple[RecordingRef, Recording]]) -> None:
        """Put recordings and their references at ``index`` of the list, in order (a folder
        added at once: the widgets hear of it once)."""
        before = self.pairs
        at = self._session_index(before[index][0]) if index < len(before) else None
        for k, (ref, recording) in enumerate(pairs):
            self.session.add(ref, None if at is None else at + k)  # a taken id: a suffix
            # through the session's filter (raw, with the reason among its warnings, where
            # the filter cannot apply)
            self._loaded[ref.id] = conditioned(recording, self.session.lowpass)[0]
        if not before and pairs:
            self.current = 0
            self.phoneme = ""  # the first recording: select its first phoneme
        self._reset_selection()
        self.recordingsChanged.emit()
        self.changed.emit(ALL, ALL)

    def remove_recording(self, index: int) -> tuple[RecordingRef, Recording]:
        """Take the recording at ``index`` out of the list and of the session."""
        return self.remove_recordings(index, 1)[0]

    def remove_recordings(self, index: int, count: int
                          ) -> list[tuple[RecordingRef, Recording]]:
        """Take ``count`` recordings from ``index`` on out of the list and of the session."""
        gone = self.pairs[index:index + count]
        for ref, _ in gone:
            del self.session.recordings[self._session_index(ref)]
            del self._loaded[ref.id]
        end = index + len(gone)
        self.overlays = {i - len(gone) * (i >= end) for i in self.overlays
                         if not index <= i < end}
        self.current = min(self.current, max(0, len(self.recordings) - 1))
        self._reset_selection()
        self.recordingsChanged.emit()
        self.changed.emit(ALL, ALL)
        return gone

    # -- proposal ---------------------------------------------------------------------
    def proposal_edits(self, phoneme: str = ALL, channel: str = ALL) -> Edits:
        """What was edited since the proposal's refinement started from its seed (nothing
        without a proposal): an accept keeps it (:meth:`decide`). ``phoneme``, ``channel``:
        only they changed since the last call (what :attr:`changed` said), so only they are
        compared again (a slider step stays cheap)."""
        res = self.proposal
        if res is None:
            return Edits()
        if phoneme and channel and self._edits[0] is res:
            values = {k: v for k, v in self._edits[1].items() if k[:2] != (phoneme, channel)}
            values.update(edited_since(res.seed, self.preset, (phoneme, channel)))
        else:
            values = edited_since(res.seed, self.preset)
        self._edits = (res, values)
        variant = self.preset.variant
        return Edits(dict(values), None if variant == res.seed.variant else variant)

    def set_proposal(self, result: RefineResult | None) -> None:
        self.proposal = result
        self.proposal_preset = None if result is None else result.proposal.copy()
        self.proposalChanged.emit()
