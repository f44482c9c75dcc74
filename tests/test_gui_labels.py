"""Editing the tiers in the window: drag a boundary (snapping, Shift, its neighbours), insert
at the cursor, delete, rename in place, split a word; each one undo step, the model's curve
following, refusals said in the status line."""

from __future__ import annotations

import time

import numpy as np
import pytest
from PySide6 import QtCore, QtWidgets

from core.label_edits import PHONES, WORDS
from gui.messages import fmt_mm
from tests.gui_support import (
    make_window,
    mouse_drag,
    mouse_move_gap_s,
    send_mouse,
    settle,
    view_to_widget,
)


@pytest.fixture(autouse=True)
def _settings(isolated_settings):
    """Never the user's settings; closing an edited window discards without asking."""
    return isolated_settings


def _tier_pos(win, t: float, tier: str):
    """Where time ``t`` of ``tier`` is in the plots' viewport."""
    plot = win.plots.acoustic.tier_plot
    return view_to_widget(win.plots, plot, t, 0.5 if tier == PHONES else 1.5)


def _zoom(win, a: float, b: float) -> None:
    for cp in win.plots.plots.values():
        cp.plot.getViewBox().setXRange(a, b, padding=0)
    settle()


def _double_click(widget, pos) -> None:
    """A double-click as a mouse makes it: press, release, double-click, release."""
    left, none = QtCore.Qt.MouseButton.LeftButton, QtCore.Qt.MouseButton.NoButton
    time.sleep(mouse_move_gap_s())
    send_mouse(widget, QtCore.QEvent.Type.MouseMove, pos, none)
    for kind, buttons in ((QtCore.QEvent.Type.MouseButtonPress, left),
                          (QtCore.QEvent.Type.MouseButtonRelease, none),
                          (QtCore.QEvent.Type.MouseButtonDblClick, left),
                          (QtCore.QEvent.Type.MouseButtonRelease, none)):
        send_mouse(widget, kind, pos, buttons)
    settle()


def _menu_pick(win, qtbot, at, title: str) -> bool:
    """Right-click at ``at`` and choose the context menu's entry starting with ``title``;
    whether it was enabled."""
    qtbot.mouseClick(win.plots.viewport(), QtCore.Qt.MouseButton.RightButton, pos=at.toPoint())
    menu = win.plots.labels.open_menu
    assert menu is not None and menu.isVisible()
    hit = next(a for a in menu.actions() if a.text().startswith(title))
    menu.hide()
    if hit.isEnabled():
        hit.trigger()
    return hit.isEnabled()


def _model(win, ch="LO"):
    return np.array(win.plots.plots[ch].model.yData, dtype=float)


def test_dragging_a_phone_boundary_moves_it_the_model_and_is_one_undo_step(qtbot):
    win = make_window(qtbot)
    doc = win.doc
    rec0 = doc.recording
    x = rec0.phones[4].start  # B | ER1 inside "birch": a phone boundary only
    _zoom(win, 0.1, 0.8)
    item = win.plots.labels.item
    start = _tier_pos(win, x, PHONES)
    # the pointer over it: a double arrow and the boundary highlighted
    time.sleep(mouse_move_gap_s())
    send_mouse(win.plots.viewport(), QtCore.QEvent.Type.MouseMove, start,
               QtCore.Qt.MouseButton.NoButton)
    QtWidgets.QApplication.processEvents()
    assert item.hot == (PHONES, pytest.approx(x))
    assert item.cursor().shape() == QtCore.Qt.CursorShape.SizeHorCursor
    before = _model(win)
    errors_before = win.error_table.channel_error("LO")[0]
    px = (win.plots.acoustic.tier_plot.getViewBox().viewRange()[0][1] - 0.1) / \
        win.plots.acoustic.tier_plot.getViewBox().width()
    mid = []

    def moved(k: int) -> None:  # noqa: ARG001
        mid.append(doc.recording.phones[4].start)
        assert item.hot == (PHONES, mid[-1])  # the boundary dragged stays highlighted

    mouse_drag(win.plots.viewport(), start, start + QtCore.QPointF(40, 0), between=moved,
               modifiers=QtCore.Qt.KeyboardModifier.ShiftModifier)  # no snapping
    new = doc.recording.phones[4].start
    assert new == pytest.approx(x + 40 * px, abs=2 * px)
    assert mid[3] < mid[-1] and mid[0] > x  # it followed the mouse, previewed
    assert doc.recording.phones[3].end == new  # B got longer
    assert doc.undo_stack.count() == 1
    assert doc.session.recordings[0].edited_labels["phones"][4][1] == new
    after = _model(win)
    assert after.shape == before.shape and np.max(np.abs(after - before)) > 0.05
    # the error table follows: its LO row is the error of the curve drawn now
    row = [win.error_table.item(r, 0).text() for r in range(win.error_table.rowCount())]
    lo = row.index("LO")
    rmse, _, _ = win.error_table.channel_error("LO")
    assert win.error_table.item(lo, 1).text() == fmt_mm(rmse)
    assert rmse != pytest.approx(errors_before, abs=1e-6)
    doc.undo_stack.undo()
    assert doc.recording.phones[4].start == x
    assert doc.session.recordings[0].edited_labels is None
    assert np.allclose(_model(win), before)
    # the drag over, the pointer finds the boundaries again
    for at, hot in ((start + QtCore.QPointF(20, 0), None), (start, (PHONES, x))):
        time.sleep(mouse_move_gap_s())
        send_mouse(win.plots.viewport(), QtCore.QEvent.Type.MouseMove, at,
                   QtCore.Qt.MouseButton.NoButton)
        QtWidgets.QApplication.processEvents()
        assert item.hot == (None if hot is None else (PHONES, pytest.approx(x)))


def test_a_drag_snaps_and_stops_at_the_neighbour(qtbot):
    from core.label_edits import SNAP_S, snap_time

    win = make_window(qtbot)
    doc = win.doc
    rec = doc.recording
    x = rec.phones[4].start
    _zoom(win, x - 0.03, x + 0.03)  # 60 ms across the plot: snapping is many pixels
    vb = win.plots.acoustic.tier_plot.getViewBox()
    start = _tier_pos(win, x, PHONES)
    end = start + QtCore.QPointF(37, 0)
    aimed = vb.mapSceneToView(win.plots.mapToScene(end.toPoint())).x()
    want, what = snap_time(rec, aimed, doc.channel)
    assert what is not None and want != pytest.approx(aimed, abs=1e-5)
    mouse_drag(win.plots.viewport(), start, end)
    assert doc.recording.phones[4].start == pytest.approx(want, abs=1e-9)
    assert abs(want - aimed) <= SNAP_S
    assert f"snapped to {what}" in win.status.currentMessage()
    # with Shift, where the mouse is
    doc.undo_stack.undo()
    mouse_drag(win.plots.viewport(), start, end,
               modifiers=QtCore.Qt.KeyboardModifier.ShiftModifier)
    assert doc.recording.phones[4].start == pytest.approx(aimed, abs=1e-4)
    # dragged far past ER1's end: it stops 1 ms short of it, with a message
    doc.undo_stack.undo()
    _zoom(win, 0.1, 0.8)
    er_end = rec.phones[4].end
    start = _tier_pos(win, x, PHONES)
    mouse_drag(win.plots.viewport(), start, _tier_pos(win, 0.75, PHONES))
    assert doc.recording.phones[4].start == pytest.approx(er_end - 0.001)
    assert "stopped" in win.status.currentMessage() and "ER1" in win.status.currentMessage()
    assert [p.label for p in doc.recording.phones] == [p.label for p in rec.phones]
    assert doc.undo_stack.count() == 1


def test_a_word_boundary_moves_the_phone_boundary_with_it(qtbot):
    win = make_window(qtbot)
    doc = win.doc
    rec = doc.recording
    w = rec.words[2]  # BIRCH | CANOE
    _zoom(win, 0.3, 1.0)
    start = _tier_pos(win, w.end, WORDS)
    mouse_drag(win.plots.viewport(), start, start + QtCore.QPointF(-25, 0),
               modifiers=QtCore.Qt.KeyboardModifier.ShiftModifier)
    now = doc.recording
    assert now.words[2].end < w.end
    k = next(i for i, p in enumerate(rec.phones) if p.start == w.end)
    assert now.phones[k].start == now.words[2].end == now.words[3].start
    assert doc.undo_stack.count() == 1


def test_insert_at_the_cursor_names_the_new_part_and_rename_refuses_empty(qtbot):
    win = make_window(qtbot)
    doc = win.doc
    rec = doc.recording
    _zoom(win, 0.1, 0.8)
    doc.set_cursor(0.42)  # inside ER1
    n = len(rec.phones)
    win.action_set["insert_phone_boundary"].trigger()
    assert len(doc.recording.phones) == n + 1 and doc.undo_stack.count() == 1
    line = win.plots.labels.line
    assert line is not None and line.isVisible() and line.text() == "ER1"
    # an empty label is refused, the editor stays, nothing changes
    line.clear()
    qtbot.keyClick(line, QtCore.Qt.Key.Key_Return)
    assert "empty" in win.status.currentMessage()
    assert win.plots.labels.line is line and doc.undo_stack.count() == 1
    qtbot.keyClicks(line, "R")
    qtbot.keyClick(line, QtCore.Qt.Key.Key_Return)
    k = doc.recording.phones.index(next(p for p in doc.recording.phones if p.start == 0.42))
    assert doc.recording.phones[k].label == "R" and doc.recording.phones[k - 1].label == "ER1"
    assert doc.undo_stack.count() == 2 and win.plots.labels.line is None
    assert "R" in doc.phonemes()
    doc.undo_stack.undo()
    doc.undo_stack.undo()
    assert [p.label for p in doc.recording.phones] == [p.label for p in rec.phones]


def test_double_click_renames_in_place_and_escape_leaves_it(qtbot):
    win = make_window(qtbot)
    doc = win.doc
    rec = doc.recording
    _zoom(win, 0.1, 0.8)
    b = rec.phones[3]  # B
    before = _model(win)
    at = _tier_pos(win, b.mid, PHONES)
    _double_click(win.plots.viewport(), at)
    line = win.plots.labels.line
    assert line is not None and line.text() == "B"
    qtbot.keyClick(line, QtCore.Qt.Key.Key_Escape)
    assert win.plots.labels.line is None and doc.undo_stack.count() == 0
    _double_click(win.plots.viewport(), at)
    line = win.plots.labels.line
    line.selectAll()
    qtbot.keyClicks(line, "W")
    qtbot.keyClick(line, QtCore.Qt.Key.Key_Return)
    assert doc.recording.phones[3].label == "W" and doc.undo_stack.count() == 1
    # the model is driven by the labels: a W is not a B
    assert np.max(np.abs(_model(win) - before)) > 0.05


def test_context_menu_deletes_a_boundary_and_splits_a_word(qtbot, monkeypatch):
    win = make_window(qtbot)
    doc = win.doc
    rec = doc.recording
    _zoom(win, 0.1, 0.8)
    x = rec.phones[4].start  # B | ER1
    assert _menu_pick(win, qtbot, _tier_pos(win, x, PHONES), "Delete Boundary")
    assert len(doc.recording.phones) == len(rec.phones) - 1
    merged = doc.recording.phones[3]
    assert (merged.label, merged.end) == ("B", rec.phones[4].end)
    # away from a boundary there is nothing to delete
    assert not _menu_pick(win, qtbot, _tier_pos(win, merged.mid, PHONES), "Delete Boundary")
    # a phone boundary that is a word boundary: refused, said in the status line
    assert _menu_pick(win, qtbot, _tier_pos(win, rec.phones[3].start, PHONES),
                      "Delete Boundary")
    assert "also a word boundary" in win.status.currentMessage()
    assert doc.undo_stack.count() == 1
    # split THE into two phones, typed in the dialog
    monkeypatch.setattr(QtWidgets.QInputDialog, "getText", lambda *a, **k: ("dh ax", True))
    the = rec.words[1]
    assert _menu_pick(win, qtbot, _tier_pos(win, the.mid, WORDS), "Split Word")
    inside = [p for p in doc.recording.phones if the.start <= p.start < the.end]
    assert [p.label for p in inside] == ["dh", "ax"]
    assert inside[1].start == pytest.approx(the.mid)
    assert doc.undo_stack.count() == 2
    doc.undo_stack.undo()
    doc.undo_stack.undo()
    assert doc.recording.phones == rec.phones


def test_save_labels_as_asks_before_the_original_and_reports_failures(qtbot, tmp_path):
    import shutil

    from core.loaders import load_recording
    from core.loaders.labelfiles import read_labels
    from tests.paths import MOCHA

    for f in MOCHA.parent.iterdir():
        shutil.copy(f, tmp_path / f.name)
    rec = load_recording(tmp_path / MOCHA.name)
    original = tmp_path / "fsew0_001.lab"
    assert rec.labels_path == original
    text = original.read_text()
    win = make_window(qtbot, recordings=[rec])
    doc = win.doc
    win.plots.labels.rename(PHONES, 3, "D")
    # a new file: written at once, both tiers
    out = tmp_path / "edited.TextGrid"
    assert win.label_files.save(out)
    assert read_labels(out).phones[3].label == "D"
    assert "labels written" in win.status.currentMessage()
    # the original label file: a question first, nothing written until it is answered
    assert not win.label_files.save(original)
    box = win.messages.last
    assert box.isVisible() and "original" in box.text()
    assert original.read_text() == text
    box.reject()
    assert original.read_text() == text
    assert not win.label_files.save(original)
    yes = next(b for b in win.messages.last.buttons() if b.text() == "Overwrite")
    yes.click()
    assert read_labels(original).phones[3].label == "D"
    # a file that cannot be written: an error naming it; the labels stay edited
    bad = tmp_path / "missing" / "x.lab"
    assert not win.label_files.save(bad)
    assert "x.lab" in win.messages.last.informativeText()
    assert "does not exist" in win.messages.last.informativeText()
    assert doc.recording.phones[3].label == "D"
    assert win.action_set["save_labels_as"].isEnabled()


def test_no_label_edit_while_a_refinement_runs(qtbot):
    win = make_window(qtbot)
    doc = win.doc
    rec = doc.recording
    _zoom(win, 0.1, 0.8)
    doc.set_locked(True)  # what a running refinement does
    x = rec.phones[4].start
    start = _tier_pos(win, x, PHONES)
    mouse_drag(win.plots.viewport(), start, start + QtCore.QPointF(30, 0))
    assert doc.recording.phones[4].start == x
    assert "while the refinement runs" in win.status.currentMessage()
    doc.set_cursor(0.42)
    win.action_set["insert_phone_boundary"].trigger()
    assert doc.recording.phones == rec.phones and doc.undo_stack.count() == 0
    doc.set_locked(False)
    win.action_set["insert_phone_boundary"].trigger()
    assert len(doc.recording.phones) == len(rec.phones) + 1
