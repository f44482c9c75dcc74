"""*Save Labels As…*: the current recording's tiers, as edited, to a TextGrid or a .lab file
(:mod:`core.label_export`). The label file the recording was read from is written only after
the user says so; a file that cannot be written is reported, naming it."""

from __future__ import annotations

import os
from pathlib import Path

from PySide6 import QtCore, QtWidgets

from core.errors import UserError, shown
from core.label_edits import Tiers
from core.label_export import write_labels

from .document import Document
from .messages import Messages

LABELS_FILTER = "Praat TextGrid (*.TextGrid);;Label file, phones in seconds (*.lab)"


def _same(a: Path, b: Path | None) -> bool:
    if b is None:
        return False
    try:
        return os.path.exists(a) and os.path.samefile(a, b)
    except OSError:
        return False


class LabelFiles(QtCore.QObject):
    """Writes the current recording's labels to a file of the user's choosing."""

    def __init__(self, window: QtWidgets.QWidget, doc: Document, messages: Messages) -> None:
        super().__init__(window)
        self.window, self.doc, self.messages = window, doc, messages

    def save_as_dialog(self) -> None:
        rec = self.doc.recording
        if rec is None:
            self.messages.status("no recording whose labels to save")
            return
        start = str(rec.path.with_name(rec.path.stem + ".edited.TextGrid"))
        path, _ = QtWidgets.QFileDialog.getSaveFileName(
            self.window, "Save labels as", start, LABELS_FILTER,
            options=QtWidgets.QFileDialog.Option.DontConfirmOverwrite)
        if path:
            self.save(path)

    def save(self, path: str | Path) -> bool:
        """Write the labels to ``path``, asking first when it is the recording's own label
        file or another file that exists; whether they were written (now)."""
        rec = self.doc.recording
        if rec is None:
            return False
        target = Path(path)
        tiers = Tiers.of(rec)
        if _same(target, rec.labels_path) or _same(target, rec.path):
            self.messages.ask(
                "Overwrite the original labels?",
                f"{shown(target)} is the label file this recording was read from. Writing "
                "the edited labels over it loses the original ones (the session keeps the "
                "edited labels either way).", "Overwrite", lambda: self.write(target, tiers))
            return False
        if os.path.lexists(target):
            self.messages.ask("Replace the file?", f"{shown(target)} exists already.",
                              "Replace", lambda: self.write(target, tiers))
            return False
        return self.write(target, tiers)

    def write(self, path: Path, tiers: Tiers) -> bool:
        try:
            kind = write_labels(path, tiers)
        except UserError as exc:
            self.messages.error("Cannot save the labels", str(exc))
            return False
        self.messages.status(f"labels written to {shown(path)} ({kind}: "
                             f"{len(tiers.phones)} phones, {len(tiers.words)} words)", 10000)
        return True
