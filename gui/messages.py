"""What the window tells the user: non-blocking dialogs and the status line."""

from __future__ import annotations

import math
from collections.abc import Callable

import shiboken6
from PySide6 import QtCore, QtWidgets

from .document import Document


def fmt_mm(v: float | None) -> str:
    """A length in mm as the tables show it (a dash for none)."""
    return "\u2013" if v is None or not math.isfinite(v) else f"{v:.2f}"


class Messages(QtCore.QObject):
    """Dialogs that never block the window, and a status line that forgets stale news.

    A message in the status line describes the state it was shown in ("saved ...",
    "selected ..."); any step of the undo stack (an edit, Undo, Redo) makes it stale, so it
    is dropped then.
    """

    def __init__(self, window: QtWidgets.QMainWindow, doc: Document) -> None:
        super().__init__(window)
        self.window = window
        #: the dialog shown last (tests read it)
        self.last: QtWidgets.QMessageBox | None = None
        self.bar = window.statusBar()
        doc.undo_stack.indexChanged.connect(self._drop_stale)

    @QtCore.Slot(int)
    def _drop_stale(self, _index: int) -> None:
        if shiboken6.isValid(self.bar):  # not while the window is being destroyed
            self.bar.clearMessage()

    def status(self, text: str, ms: int = 5000) -> None:
        self.bar.showMessage(text, ms)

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
