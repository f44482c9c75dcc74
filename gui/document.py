"""The GUI's document: the session, its loaded recordings, the selection and the undo stack.

Every edit goes through a command on :attr:`Document.undo_stack` (see :mod:`gui.commands`);
the commands call the ``apply_*`` methods here, which change the session and emit
:attr:`Document.changed` with the phoneme and channel they touched, so only the affected plots
redraw. An empty string means "all".
"""

from __future__ import annotations

import copy
from pathlib import Path
from typing import Any

from PySide6 import QtCore, QtGui

from core.params import CHANNELS, PARAM_SPECS
from core.preset import Preset

from . import backend
from .curves import channels_of, segments_of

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

    def __init__(self, session: Any, recordings: list[Any] | None = None,
                 parent: QtCore.QObject | None = None) -> None:
        super().__init__(parent)
        self.session = session
        self.recordings: list[Any] = list(recordings or [])
        self.problems: list[str] = []
        self.current = 0
        self.overlays: set[int] = set()
        self.align_phone: int | None = None
        self.proposal: Any | None = None
        self.proposal_preset: Preset | None = None
        self.undo_stack = QtGui.QUndoStack(self)
        self.phoneme = ""
        self.channel = ""
        self._reset_selection()

    # -- construction -----------------------------------------------------------------
    @classmethod
    def open(cls, path: str | Path, parent: QtCore.QObject | None = None) -> Document:
        """Load a session file and its recordings; FormatError/UserError for a bad file."""
        session = backend.load_session(path)
        doc = cls(session, parent=parent)
        doc.recordings, doc.problems = backend.load_session_recordings(session)
        doc.phoneme = ""  # start on the recording's first phoneme, not the preset's first
        doc._reset_selection()
        return doc

    @classmethod
    def from_recordings(cls, paths: list[str | Path],
                        parent: QtCore.QObject | None = None) -> Document:
        """An unsaved session over recordings opened directly."""
        session = backend.new_session()
        doc = cls(session, parent=parent)
        for p in paths:
            doc.recordings.append(backend.add_recording(session, p))
        doc.undo_stack.resetClean()
        doc.phoneme = ""
        doc._reset_selection()
        return doc

    # -- what the widgets read ---------------------------------------------------------
    @property
    def preset(self) -> Preset:
        return self.session.preset

    @property
    def path(self) -> Path | None:
        p = getattr(self.session, "path", None)
        return None if p is None else Path(p)

    @property
    def recording(self) -> Any | None:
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
        chans = list(getattr(self.session, "fit_channels", None) or [])
        return chans or [c for c in self.channels() if c == "LO"] or self.channels()[:1]

    def value(self, phoneme: str, channel: str, name: str) -> float:
        return self.preset.get(phoneme, channel, name)

    def bound(self, phoneme: str, channel: str, name: str) -> Any:
        return backend.get_bound(self.session, phoneme, channel, name)

    def history(self) -> list[Any]:
        return list(getattr(self.session, "history", None) or [])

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

    def apply_bound(self, phoneme: str, channel: str, name: str, bound: Any) -> None:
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

    def apply_history(self, entries: list[Any]) -> None:
        backend.set_history(self.session, entries)
        self.historyChanged.emit()

    def insert_recording(self, index: int, recording: Any, ref: Any | None) -> None:
        backend.insert_recording_ref(self.session, index, recording, ref)
        self.recordings.insert(index, recording)
        if len(self.recordings) == 1:
            self.current = 0
            self.phoneme = ""  # the first recording: select its first phoneme
        self._reset_selection()
        self.recordingsChanged.emit()
        self.changed.emit(ALL, ALL)

    def remove_recording(self, index: int) -> tuple[Any, Any]:
        ref = backend.remove_recording_ref(self.session, index)
        rec = self.recordings.pop(index)
        self.overlays = {i - (i > index) for i in self.overlays if i != index}
        self.current = min(self.current, max(0, len(self.recordings) - 1))
        self._reset_selection()
        self.recordingsChanged.emit()
        self.changed.emit(ALL, ALL)
        return rec, ref

    # -- proposal ---------------------------------------------------------------------
    def set_proposal(self, result: Any | None) -> None:
        self.proposal = result
        self.proposal_preset = None if result is None else result.proposal.copy()
        self.proposalChanged.emit()

    # -- snapshot for autosave / tests -------------------------------------------------
    def preset_snapshot(self) -> Preset:
        return self.preset.copy()

    def history_snapshot(self) -> list[Any]:
        return copy.deepcopy(self.history())

    def spec(self, name: str) -> Any:
        return PARAM_SPECS[name]
