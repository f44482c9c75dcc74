"""Undo commands: every edit of the session is one of these on the document's QUndoStack.

A slider drag pushes one :class:`SetParam` per step with the same ``stroke`` token; they merge
into a single undo step. A target drag previews without the stack and pushes one
:class:`MoveTarget` on release.
"""

from __future__ import annotations

import dataclasses
from typing import TYPE_CHECKING

from PySide6 import QtGui

from core import units
from core.label_edits import Tiers
from core.options import RefineOptions
from core.preset import Preset
from core.recording import Recording
from core.session import ParamBound, RecordingRef

from .document import Document
from .proposal_edits import Edits

if TYPE_CHECKING:  # jax loads with core.refine: only when a refinement runs
    from core.refine import RefineResult

_SET_PARAM_ID = 1001


def _change(name: str, old: float, new: float) -> str:
    """``10 \u2192 7 ms``: a parameter's old and new value in the unit it is shown in."""
    u = units.unit(name)
    return (f"{units.number_text(name, old)} \u2192 {units.number_text(name, new)}"
            + (f" {u}" if u else ""))


class SetParam(QtGui.QUndoCommand):
    """Set one parameter of one phoneme on one channel."""

    def __init__(self, doc: Document, phoneme: str, channel: str, name: str, old: float,
                 new: float, stroke: int | None = None) -> None:
        super().__init__(f"{name} of {phoneme} on {channel}: {_change(name, old, new)}")
        self.doc, self.phoneme, self.channel, self.name = doc, phoneme, channel, name
        self.old, self.new, self.stroke = old, new, stroke

    def id(self) -> int:
        return _SET_PARAM_ID if self.stroke is not None else -1

    def mergeWith(self, other: QtGui.QUndoCommand) -> bool:
        if not isinstance(other, SetParam) or other.stroke != self.stroke:
            return False
        if (other.phoneme, other.channel, other.name) != (self.phoneme, self.channel, self.name):
            return False
        self.new = other.new
        self.setText(f"{self.name} of {self.phoneme} on {self.channel}: "
                     f"{_change(self.name, self.old, self.new)}")
        return True

    def redo(self) -> None:
        self.doc.apply_param(self.phoneme, self.channel, self.name, self.new)

    def undo(self) -> None:
        self.doc.apply_param(self.phoneme, self.channel, self.name, self.old)


class MoveTarget(QtGui.QUndoCommand):
    """Move a target: its amplitude T and its time offset dt together."""

    def __init__(self, doc: Document, phoneme: str, channel: str,
                 old: tuple[float, float], new: tuple[float, float]) -> None:
        super().__init__(f"move target of {phoneme} on {channel} to "
                         f"{units.value_text('T', new[0])}, {units.value_text('dt', new[1])}")
        self.doc, self.phoneme, self.channel = doc, phoneme, channel
        self.old, self.new = old, new

    def _apply(self, v: tuple[float, float]) -> None:
        self.doc.apply_params(self.phoneme, self.channel, {"T": v[0], "dt": v[1]})

    def redo(self) -> None:
        self._apply(self.new)

    def undo(self) -> None:
        self._apply(self.old)


class SetBound(QtGui.QUndoCommand):
    """Change a parameter's refinement bounds or its free/fixed flag."""

    def __init__(self, doc: Document, phoneme: str, channel: str, name: str, old: ParamBound,
                 new: ParamBound, text: str) -> None:
        super().__init__(text)
        self.doc, self.phoneme, self.channel, self.name = doc, phoneme, channel, name
        self.old, self.new = old, new

    def redo(self) -> None:
        self.doc.apply_bound(self.phoneme, self.channel, self.name, self.new)

    def undo(self) -> None:
        self.doc.apply_bound(self.phoneme, self.channel, self.name, self.old)


class SetVariant(QtGui.QUndoCommand):
    def __init__(self, doc: Document, old: str, new: str) -> None:
        super().__init__(f"model variant: {old} \u2192 {new}")
        self.doc, self.old, self.new = doc, old, new

    def redo(self) -> None:
        self.doc.apply_variant(self.new)

    def undo(self) -> None:
        self.doc.apply_variant(self.old)


class ReplacePreset(QtGui.QUndoCommand):
    """Swap the whole preset (import a preset file)."""

    def __init__(self, doc: Document, new: Preset, text: str) -> None:
        super().__init__(text)
        self.doc = doc
        self.old = doc.preset.copy()
        self.new = new.copy()

    def redo(self) -> None:
        self.doc.apply_preset(self.new)

    def undo(self) -> None:
        self.doc.apply_preset(self.old)


class DecideProposal(QtGui.QUndoCommand):
    """Accept a refinement (its proposal becomes the session's values) or reject it, through
    :meth:`core.session.Session.accept` / :meth:`~core.session.Session.reject`; undo restores
    the preset and the history as they were. ``keep``: values edited after the proposal
    arrived (:meth:`Document.proposal_edits`), which an accept leaves as the user set them;
    the history entry says which."""

    def __init__(self, doc: Document, result: RefineResult, accepted: bool,
                 keep: Edits | None = None) -> None:
        super().__init__("accept refinement" if accepted else "reject refinement")
        self.doc, self.accepted = doc, accepted
        self.keep = keep if accepted and keep else Edits()
        self.entry = result.history_entry()
        if self.keep:
            self.entry.message += (" (accepted keeping what was edited after the proposal "
                                   f"arrived: {self.keep.names()})")
        self.old_preset = doc.preset.copy()
        self.old_history = list(doc.history())

    def redo(self) -> None:
        self.doc.decide(self.entry, self.accepted, self.keep)

    def undo(self) -> None:
        self.entry.accepted = None
        self.doc.apply_preset(self.old_preset)
        self.doc.apply_history(list(self.old_history))


class AddRecording(QtGui.QUndoCommand):
    """Add a recording and its session reference (from
    :meth:`core.session.Session.open_recording`)."""

    def __init__(self, doc: Document, ref: RecordingRef, recording: Recording) -> None:
        super().__init__(f"add recording {recording.path.name}")
        self.doc, self.ref, self.recording = doc, ref, recording
        self.index = len(doc.pairs)

    def redo(self) -> None:
        self.doc.insert_recording(self.index, self.ref, self.recording)

    def undo(self) -> None:
        self.ref, self.recording = self.doc.remove_recording(self.index)


class AddRecordings(QtGui.QUndoCommand):
    """Add many recordings at once (a folder, an EMU database) as one step."""

    def __init__(self, doc: Document, pairs: list[tuple[RecordingRef, Recording]],
                 text: str) -> None:
        super().__init__(text)
        self.doc, self.pairs = doc, list(pairs)
        self.index = len(doc.pairs)

    def redo(self) -> None:
        self.doc.insert_recordings(self.index, self.pairs)

    def undo(self) -> None:
        self.pairs = self.doc.remove_recordings(self.index, len(self.pairs))


class RelinkRecordings(QtGui.QUndoCommand):
    """Recordings found again where their data moved: their new paths, loaded (undo: the
    old paths, not loaded, as before)."""

    def __init__(self, doc: Document, pairs: list[tuple[RecordingRef, Recording]],
                 text: str) -> None:
        super().__init__(text)
        self.doc, self.pairs = doc, list(pairs)
        ids = {ref.id for ref, _ in pairs}
        self.old = [r for r in doc.session.recordings if r.id in ids]

    def redo(self) -> None:
        self.doc.apply_relink([ref for ref, _ in self.pairs],
                              {ref.id: rec for ref, rec in self.pairs})

    def undo(self) -> None:
        self.doc.apply_relink(self.old, {ref.id: None for ref in self.old})


class RemoveRecording(QtGui.QUndoCommand):
    def __init__(self, doc: Document, index: int) -> None:
        self.doc, self.index = doc, index
        self.ref, self.recording = doc.pairs[index]
        super().__init__(f"remove recording {self.recording.path.name}")

    def redo(self) -> None:
        self.ref, self.recording = self.doc.remove_recording(self.index)

    def undo(self) -> None:
        self.doc.insert_recording(self.index, self.ref, self.recording)


class SetRecordingRef(QtGui.QUndoCommand):
    """Change how the session uses a recording: its role (fit / validate), its fit span."""

    def __init__(self, doc: Document, index: int, role: str,
                 fit_span: tuple[float, float] | None, text: str) -> None:
        super().__init__(text)
        self.doc, self.index = doc, index
        ref = doc.pairs[index][0]
        self.old, self.new = (ref.role, ref.fit_span), (role, fit_span)

    def redo(self) -> None:
        self.doc.apply_ref(self.index, *self.new)

    def undo(self) -> None:
        self.doc.apply_ref(self.index, *self.old)


class SetRecordingSpeaker(QtGui.QUndoCommand):
    """Name who speaks in a recording (None: a speaker of its own)."""

    def __init__(self, doc: Document, index: int, speaker: str | None, text: str) -> None:
        super().__init__(text)
        self.doc, self.index = doc, index
        self.old, self.new = doc.pairs[index][0].speaker, speaker

    def redo(self) -> None:
        self.doc.apply_speaker(self.index, self.new)

    def undo(self) -> None:
        self.doc.apply_speaker(self.index, self.old)


class SetRecordingRate(QtGui.QUndoCommand):
    """Set the speech rate the model takes for a recording (None: from its labels)."""

    def __init__(self, doc: Document, index: int, rate: float | None, text: str) -> None:
        super().__init__(text)
        self.doc, self.index = doc, index
        self.old, self.new = doc.pairs[index][0].rate_override, rate

    def redo(self) -> None:
        self.doc.apply_rate(self.index, self.new)

    def undo(self) -> None:
        self.doc.apply_rate(self.index, self.old)


class SetSettings(QtGui.QUndoCommand):
    """Change the session's refinement settings (fit channels, λ, tie, caps, starts)."""

    def __init__(self, doc: Document, new: RefineOptions, text: str) -> None:
        super().__init__(text)
        self.doc = doc
        self.old = dataclasses.replace(doc.session.settings)
        self.new = dataclasses.replace(new)

    def redo(self) -> None:
        self.doc.apply_settings(self.new)

    def undo(self) -> None:
        self.doc.apply_settings(self.old)


class SetLabels(QtGui.QUndoCommand):
    """Edit the labels of a recording (a boundary moved, inserted or deleted, a segment
    renamed, a word split): its tiers before and after, stored in its session reference as
    edited labels (undo restores what the reference held)."""

    def __init__(self, doc: Document, index: int, old: Tiers, new: Tiers, text: str) -> None:
        super().__init__(text)
        self.doc, self.index, self.old, self.new = doc, index, old, new
        self.old_stored = doc.pairs[index][0].edited_labels

    def redo(self) -> None:
        self.doc.apply_labels(self.index, self.new, self.new.to_json())

    def undo(self) -> None:
        self.doc.apply_labels(self.index, self.old, self.old_stored)
