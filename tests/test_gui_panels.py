"""The side panels of the window: the Parameters panel's value boxes, the table of
parameters, and how the panels share the window with the plots."""

from __future__ import annotations

import pytest
from PySide6 import QtCore, QtWidgets

from tests.gui_support import make_window

pytestmark = pytest.mark.usefixtures("isolated_settings")

CTRL = QtCore.Qt.KeyboardModifier.ControlModifier


def type_into(qtbot, box: QtWidgets.QAbstractSpinBox, text: str, confirm: bool) -> None:
    box.setFocus()
    box.selectAll()
    qtbot.keyClicks(box, text)
    if confirm:
        qtbot.keyClick(box, QtCore.Qt.Key.Key_Return)


def test_ctrl_z_in_a_value_box_first_takes_back_the_typing_then_undoes(qtbot):
    """Before the fix the first Ctrl+Z with typing in the box undid a document step."""
    win = make_window(qtbot)
    doc = win.doc
    ph, ch = doc.phoneme, doc.channel
    win.activateWindow()
    a0 = doc.value(ph, ch, "a")
    a_box = win.panel.rows["a"].spin
    type_into(qtbot, a_box, "0.5", confirm=True)  # one document step
    assert doc.value(ph, ch, "a") == pytest.approx(0.5)
    steps = doc.undo_stack.index()
    t_box = win.panel.rows["T"].spin
    t0 = doc.value(ph, ch, "T")
    type_into(qtbot, t_box, "7.25", confirm=False)
    assert t_box.lineEdit().text() == "7.25" and doc.value(ph, ch, "T") == t0
    qtbot.keyClick(t_box, QtCore.Qt.Key.Key_Z, CTRL)
    # the typing is gone, the box shows the value, and the document is as it was
    assert t_box.lineEdit().text() == t_box.textFromValue(t0 * win.panel.rows["T"].scale)
    assert doc.undo_stack.index() == steps
    assert doc.value(ph, ch, "a") == pytest.approx(0.5)
    assert doc.value(ph, ch, "T") == t0
    # the next Ctrl+Z is the document's
    qtbot.keyClick(t_box, QtCore.Qt.Key.Key_Z, CTRL)
    assert doc.undo_stack.index() == steps - 1
    assert doc.value(ph, ch, "a") == pytest.approx(a0)
    assert a_box.value() == pytest.approx(a0)
