"""The GUI's document: the session, its loaded recordings, the selection and the undo stack.

Every edit goes through a command on :attr:`Document.undo_stack` (see :mod:`gui.commands`);
the commands call the ``apply_*`` methods here, which change the session and emit
:attr:`Document.changed` with the phoneme and channel they touched, so only the affected plots
redraw. An empty string means "all".
"""

from __future__ import annotations

from pathlib import Path
from typing import TYPE_CHECKING

from PySide6 import QtCore, QtGui

from core.params import CHANNELS
from core.preset import Preset
from core.recording import Recording
from core.session import HistoryEntry, ParamBound, RecordingRef, Session

from . import backend
from .curves import channels_of, segments_of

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
    #: the session's file path changed (Save As, Open)
    pathChanged = QtCore.Signal()
    #: another session is about to replace this one (:meth:`reset`): stop what runs on it
    aboutToReset = QtCore.Signal()
    #: the time cursor moved (s, on the current recording's time axis)
    cursorMoved = QtCore.Signal(float)
    #: parameter editing was locked (a refinement runs) or unlocked
    lockChanged = QtCore.Signal(bool)

    def __init__(self, session: Session, recordings: list[Recording] | None = None,
                 parent: QtCore.QObject | None = None) -> None:
        super().__init__(parent)
        self.session = session
        self.recordings: list[Recording] = list(recordings or [])
        self.problems: list[str] = []
        self.current = 0
        self.overlays: set[int] = set()
        self.align_phone: int | None = None
        self.proposal: RefineResult | None = None
        self.proposal_preset: Preset | None = None
        self.undo_stack = QtGui.QUndoStack(self)
        self.phoneme = ""
        self.channel = ""
        self._cursor = 0.0
        self.locked = False
        self._reset_selection()

    # -- another session, in place ----------------------------------------------------
    def load(self, path: str | Path, *, as_path: Path | None = None) -> None:
        """Replace the session by a session file and its recordings.

        FormatError/UserError for a bad file, and then nothing has changed. ``as_path``: the
        file the session belongs to when ``path`` is its autosave (a recovery: the document
        starts modified)."""
        session = backend.load_session(path)
        recordings, problems = backend.load_session_recordings(session)
        if as_path is not None:
            backend.set_session_path(session, as_path)
        self.reset(session, recordings, problems)
        if as_path is not None:
            self.undo_stack.resetClean()

    def reset(self, session: Session, recordings: list[Recording],
              problems: list[str] | None = None) -> None:
        """Edit ``session`` from now on: the same document, its undo history cleared."""
        self.aboutToReset.emit()
        self.session = session
        self.recordings = list(recordings)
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
    def recording(self) -> Recording | None:
        if 0 <= self.current < len(self.recordings):
            return self.recordings[self.current]
        return None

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
                ph = self.preset.label_map(s.label)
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
        return backend.get_bound(self.session, phoneme, channel, name)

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
        backend.set_bound(self.session, phoneme, channel, name, bound)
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

    def apply_history(self, entries: list[HistoryEntry]) -> None:
        backend.set_history(self.session, entries)
        self.historyChanged.emit()

    def insert_recording(self, index: int, recording: Recording,
                         ref: RecordingRef | None) -> None:
        backend.insert_recording_ref(self.session, index, recording, ref)
        self.recordings.insert(index, recording)
        if len(self.recordings) == 1:
            self.current = 0
            self.phoneme = ""  # the first recording: select its first phoneme
        self._reset_selection()
        self.recordingsChanged.emit()
        self.changed.emit(ALL, ALL)

    def remove_recording(self, index: int) -> tuple[Recording, RecordingRef]:
        ref = backend.remove_recording_ref(self.session, index)
        rec = self.recordings.pop(index)
        self.overlays = {i - (i > index) for i in self.overlays if i != index}
        self.current = min(self.current, max(0, len(self.recordings) - 1))
        self._reset_selection()
        self.recordingsChanged.emit()
        self.changed.emit(ALL, ALL)
        return rec, ref

    # -- proposal ---------------------------------------------------------------------
    def set_proposal(self, result: RefineResult | None) -> None:
        self.proposal = result
        self.proposal_preset = None if result is None else result.proposal.copy()
        self.proposalChanged.emit()
