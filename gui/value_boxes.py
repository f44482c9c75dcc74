"""The value boxes of the panels: what Ctrl+Z does in them, how a bound is written, and a
width that shows the whole text.

A box holding typing not yet confirmed (Return or leaving it) takes the first Ctrl+Z back
to its value; otherwise Ctrl+Z and redo are the window's (the document's undo). A bound box
writes its number without trailing zeros (``10000``, ``0.5``).
"""

from __future__ import annotations

from collections.abc import Iterable

from PySide6 import QtCore, QtGui, QtWidgets


def pass_undo_to_window(widget: QtWidgets.QAbstractSpinBox) -> None:
    """Ctrl+Z / redo in ``widget`` (a value box) reach the window's undo, not the box's,
    except while the box holds typing not yet confirmed (Return or leaving the box): then
    the first Ctrl+Z takes the typing back to the box's value, and only the next one is the
    window's."""
    widget.installEventFilter(_UNDO_KEYS)
    for child in widget.findChildren(QtWidgets.QLineEdit):
        child.installEventFilter(_UNDO_KEYS)


def unconfirmed_typing(box: QtWidgets.QAbstractSpinBox) -> bool:
    """Whether the box shows text typed but not yet made its value."""
    if not isinstance(box, QtWidgets.QDoubleSpinBox | QtWidgets.QSpinBox):
        return False
    shown = box.prefix() + box.textFromValue(box.value()) + box.suffix()
    return box.lineEdit().text() != shown


def revert_typing(box: QtWidgets.QAbstractSpinBox) -> None:
    """The box shows its value again (the typing is dropped, nothing is set)."""
    box.lineEdit().setText(box.prefix() + box.textFromValue(box.value()) + box.suffix())
    box.selectAll()


class _UndoKeys(QtCore.QObject):
    def eventFilter(self, obj: QtCore.QObject, ev: QtCore.QEvent) -> bool:  # noqa: N802
        kind = ev.type()
        if kind not in (QtCore.QEvent.Type.ShortcutOverride, QtCore.QEvent.Type.KeyPress):
            return False
        undo = ev.matches(QtGui.QKeySequence.StandardKey.Undo)
        if not (undo or ev.matches(QtGui.QKeySequence.StandardKey.Redo)):
            return False
        box = obj if isinstance(obj, QtWidgets.QAbstractSpinBox) else obj.parent()
        typing = isinstance(box, QtWidgets.QAbstractSpinBox) and unconfirmed_typing(box)
        if kind == QtCore.QEvent.Type.ShortcutOverride:
            if typing and undo:
                ev.accept()  # the box's: its key press below takes the typing back
            else:
                ev.ignore()  # not the box's: the window's shortcut takes it
            return True
        if typing and undo:  # the key press of an undo the box kept
            revert_typing(box)
            return True
        return False


_UNDO_KEYS = _UndoKeys()


class BoundBox(QtWidgets.QDoubleSpinBox):
    """A number box that writes its value without trailing zeros (a bound: ``10000``)."""

    def textFromValue(self, value: float) -> str:  # noqa: N802 (Qt API)
        text = self.locale().toString(float(value), "f", self.decimals())
        point = self.locale().decimalPoint()
        if point in text:
            text = text.rstrip("0").rstrip(point)
        return "0" if text == "-0" else text


def fit_width(box: QtWidgets.QAbstractSpinBox, values: Iterable[float]) -> None:
    """Make ``box`` at least wide enough to show each of ``values`` and its own value
    whole (Qt sizes a box for the ends of its range, which may be far wider than any value
    it shows), never narrower than it is."""
    fm = box.fontMetrics()
    fixed = box.prefix() + box.suffix() + " " if isinstance(
        box, QtWidgets.QDoubleSpinBox | QtWidgets.QSpinBox) else " "

    def width(v: float) -> int:
        return fm.horizontalAdvance(box.textFromValue(v) + fixed)

    ends = max(width(box.minimum()), width(box.maximum()))
    chrome = box.sizeHint().width() - ends  # the buttons, the frame, the cursor's room
    need = chrome + max(width(v) for v in (*values, box.value()))
    if need > box.minimumWidth():
        box.setMinimumWidth(need)
