"""What the window tells the user: non-blocking dialogs and the status line."""

from __future__ import annotations

import math
from collections.abc import Callable

import shiboken6
from PySide6 import QtCore, QtWidgets

from .document import Document


def warnings_line(warnings: list[str], most: int = 90,
                  rest: str = "hover the recording in Recordings") -> str:
    """A recording's load warnings in one line: the first (cut after ``most`` characters)
    and how many more (``rest`` says where they are)."""
    first = warnings[0] if len(warnings[0]) <= most else warnings[0][:most - 1] + "\u2026"
    more = len(warnings) - 1
    return first + (f" (+{more} more: {rest})" if more else "")


def fmt_mm(v: float | None) -> str:
    """A length in mm as the tables show it (a dash for none)."""
    return "\u2013" if v is None or not math.isfinite(v) else f"{v:.2f}"


class Messages(QtCore.QObject):
    """Dialogs that never block the window, and a status line that forgets stale news.

    A message in the status line describes the state it was shown in ("saved ...",
    "selected ..."); any step of the undo stack (an edit, Undo, Redo) makes it stale, so it
    is dropped then. When another recording opens or is selected, what its loader noticed
    (its load warnings) is shown there, after what the step itself said.
    """

    def __init__(self, window: QtWidgets.QMainWindow, doc: Document) -> None:
        super().__init__(window)
        self.window, self.doc = window, doc
        #: the dialog shown last (tests read it)
        self.last: QtWidgets.QMessageBox | None = None
        self.bar = window.statusBar()
        self._noted: object = None  # the recording whose warnings were shown last
        doc.undo_stack.indexChanged.connect(self._drop_stale)
        doc.recordingsChanged.connect(self._on_recordings)

    @QtCore.Slot(int)
    def _drop_stale(self, _index: int) -> None:
        if shiboken6.isValid(self.bar):  # not while the window is being destroyed
            self.bar.clearMessage()

    def status(self, text: str, ms: int = 5000) -> None:
        self.bar.showMessage(text, ms)

    def _on_recordings(self) -> None:
        rec = self.doc.recording
        if rec is not self._noted:
            self._noted = rec
            if rec is not None and rec.warnings:  # once the step has said its own news
                QtCore.QTimer.singleShot(0, self, self._show_warnings)

    def _show_warnings(self) -> None:
        """The selected recording's load warnings on the status line (after what is there,
        unless that is only the selection)."""
        rec = self.doc.recording
        if rec is None or not rec.warnings or not shiboken6.isValid(self.bar):
            return
        note = f"{rec.path.name}: \u26a0 {warnings_line(rec.warnings, 200)}"
        before = self.bar.currentMessage()
        if before and not before.startswith("selected:"):
            note = f"{before} \u2014 {note}"
        self.bar.showMessage(note, 20000)

    def error(self, title: str, text: str) -> QtWidgets.QMessageBox:
        """A non-blocking error dialog (the window stays alive behind it).

        ``title`` is repeated as the dialog's headline (some platforms show no window
        titles); ``text`` (which names the file and the problem) is the detail."""
        box = QtWidgets.QMessageBox(QtWidgets.QMessageBox.Icon.Warning, title, title,
                                    QtWidgets.QMessageBox.StandardButton.Ok, self.window)
        box.setTextFormat(QtCore.Qt.TextFormat.PlainText)
        box.setInformativeText(text)
        font = box.font()
        font.setBold(True)
        for label in box.findChildren(QtWidgets.QLabel, "qt_msgbox_label"):
            label.setFont(font)
        box.setWindowModality(QtCore.Qt.WindowModality.WindowModal)
        return self._open(box)

    def ask(self, title: str, text: str, action: str,
            on_yes: Callable[[], object]) -> QtWidgets.QMessageBox:
        """A non-blocking question: ``action`` (the button that goes ahead: ``on_yes()``)
        or Cancel (nothing happens)."""
        box = QtWidgets.QMessageBox(QtWidgets.QMessageBox.Icon.Warning, title, title,
                                    QtWidgets.QMessageBox.StandardButton.Cancel, self.window)
        box.setTextFormat(QtCore.Qt.TextFormat.PlainText)
        box.setInformativeText(text)
        yes = box.addButton(action, QtWidgets.QMessageBox.ButtonRole.AcceptRole)
        box.setDefaultButton(QtWidgets.QMessageBox.StandardButton.Cancel)
        yes.clicked.connect(lambda _=False: on_yes())
        box.setWindowModality(QtCore.Qt.WindowModality.WindowModal)
        return self._open(box)

    def info(self, title: str, html: str) -> QtWidgets.QMessageBox:
        box = QtWidgets.QMessageBox(QtWidgets.QMessageBox.Icon.Information, title, html,
                                    QtWidgets.QMessageBox.StandardButton.Ok, self.window)
        box.setTextFormat(QtCore.Qt.TextFormat.RichText)
        return self._open(box)

    def _open(self, box: QtWidgets.QMessageBox) -> QtWidgets.QMessageBox:
        """Show ``box`` without blocking, kept as :attr:`last`."""
        box.setAttribute(QtCore.Qt.WidgetAttribute.WA_DeleteOnClose, False)
        self.last = box
        box.open()
        return box
