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


def paste(qtbot, table, text: str) -> None:
    QtWidgets.QApplication.clipboard().setText(text)
    table.setFocus()
    qtbot.keyClick(table, QtCore.Qt.Key.Key_V, CTRL)


def test_the_table_and_the_panel_read_and_show_dt_in_ms(qtbot):
    """Before the fix the table took and showed dt in s, the panel in ms: a pasted 7 was
    7 s."""
    win = make_window(qtbot)
    doc, table = win.doc, win.param_table
    ch = doc.channel
    doc.select(phoneme="B")
    col = {table.horizontalHeaderItem(c).text(): c for c in range(table.columnCount())}
    assert "dt (ms)" in col and "T (mm)" in col
    assert win.panel.rows["dt"].unit.text() == "ms"
    table.setCurrentCell(table.row(table.cell_of("B", "T")), col["T (mm)"])
    paste(qtbot, table, "-3.3\t7\n")
    assert doc.value("B", ch, "T") == pytest.approx(-3.3)
    assert doc.value("B", ch, "dt") == pytest.approx(0.007)  # 7 ms, as the header says
    assert table.cell_of("B", "dt").data(QtCore.Qt.ItemDataRole.EditRole) == pytest.approx(7)
    assert win.panel.rows["dt"].spin.value() == pytest.approx(7.0)


def test_a_pasted_value_outside_its_bounds_is_refused_with_the_cell_and_bounds(qtbot):
    win = make_window(qtbot)
    doc, table = win.doc, win.param_table
    ch = doc.channel
    b = doc.bound("B", ch, "dt")
    t0, dt0 = doc.value("B", ch, "T"), doc.value("B", ch, "dt")
    steps = doc.undo_stack.count()
    table.setCurrentCell(table.row(table.cell_of("B", "T")), 1)
    paste(qtbot, table, f"-3.3\t{b.upper * 1000 + 6500:g}\n")
    # all or nothing: neither T nor dt moved, no undo step, and the status line says why
    assert (doc.value("B", ch, "T"), doc.value("B", ch, "dt")) == (t0, dt0)
    assert doc.undo_stack.count() == steps
    why = win.status.currentMessage()
    assert "dt of B" in why and "outside its bounds" in why
    assert f"[{b.lower * 1000:g}, {b.upper * 1000:g}] ms" in why
    # a cell that is not a number is named too
    paste(qtbot, table, "-3.3\tfast\n")
    assert doc.value("B", ch, "T") == t0 and "'fast' is not a number" in win.status.currentMessage()


def test_the_panel_shows_a_large_dt_as_it_is(qtbot):
    """Before the fix dt = 7 s showed as a clamped 5000.0 ms."""
    win = make_window(qtbot)
    win.panel.push_value("dt", 7.0, None)
    assert win.doc.value(win.doc.phoneme, win.doc.channel, "dt") == 7.0
    spin = win.panel.rows["dt"].spin
    assert spin.value() == pytest.approx(7000.0) and spin.text() == "7000.0"
    assert shows_whole(spin, spin.text())
    assert "7000 ms is outside its bounds" in spin.toolTip()


def test_exporting_values_outside_their_bounds_asks_first_and_names_them(qtbot, tmp_path):
    import json

    win = make_window(qtbot)
    doc = win.doc
    ph, ch = doc.phoneme, doc.channel
    b = doc.bound(ph, ch, "dt")
    win.panel.push_value("dt", b.upper + 0.2, None)
    out = tmp_path / "preset.json"
    assert win.files.export_preset(out) is False
    box = win.messages.last
    assert box is not None and box.isVisible()
    assert f"dt of {ph} on {ch}: {(b.upper + 0.2) * 1000:g} ms" in box.informativeText()
    assert not out.exists()  # nothing written before the answer
    box.button(QtWidgets.QMessageBox.StandardButton.Cancel).click()
    assert not out.exists()
    win.files.export_preset(out)
    go = next(bt for bt in win.messages.last.buttons() if bt.text() == "Export Anyway")
    go.click()
    saved = json.loads(out.read_text())
    assert saved["phonemes"][ph][ch]["dt"] == pytest.approx(b.upper + 0.2)  # the file: s
    assert "outside their bounds" in win.status.currentMessage()
    # inside the bounds again: written at once, without a question
    win.panel.push_value("dt", b.upper, None)
    out.unlink()
    shown = win.messages.last
    assert win.files.export_preset(out) is True and out.exists()
    assert win.messages.last is shown


def table_tab(qtbot, win):
    dock = win.findChild(QtWidgets.QDockWidget, "dock_table")
    dock.show()
    dock.raise_()
    qtbot.waitUntil(lambda: win.param_table.isVisible())
    QtWidgets.QApplication.processEvents()
    return dock


def test_the_table_says_which_channel_it_shows(qtbot):
    win = make_window(qtbot)
    table_tab(qtbot, win)
    caption = win.findChild(QtWidgets.QLabel, "param_table_caption")
    assert caption is not None and caption.isVisible()
    assert f"<b>{win.doc.channel}</b>" in caption.text()
    assert f"{win.param_table.rowCount()} phonemes" in caption.text()
    other = next(c for c in win.doc.channels() if c != win.doc.channel)
    win.panel.channel.setCurrentText(other)
    assert win.doc.channel == other and f"<b>{other}</b>" in caption.text()


def test_the_table_opens_sorted_by_phoneme_a_to_z(qtbot):
    """Before the fix it opened sorted Z to A."""
    win = make_window(qtbot)
    table = win.param_table
    names = [table.item(r, 0).text() for r in range(table.rowCount())]
    assert len(names) > 10
    assert names == sorted(names, key=lambda n: (n.casefold(), n))
    # sorted by T, then a click on the phoneme header: A to Z again
    table_tab(qtbot, win)
    table.sortByColumn(1, QtCore.Qt.SortOrder.DescendingOrder)
    assert [table.item(r, 0).text() for r in range(table.rowCount())] != names
    fixed = table.findChild(QtWidgets.QTableView, "param_table_phonemes")
    assert fixed.horizontalHeader().sortIndicatorSection() == 1  # no arrow on phoneme
    head = fixed.horizontalHeader()
    qtbot.mouseClick(head.viewport(), QtCore.Qt.MouseButton.LeftButton,
                     pos=QtCore.QPoint(head.sectionSize(0) // 2, head.height() // 2))
    assert [table.item(r, 0).text() for r in range(table.rowCount())] == names
    assert table.horizontalHeader().sortIndicatorSection() == 0


def test_the_phoneme_column_stays_when_the_table_scrolls_sideways(qtbot):
    win = make_window(qtbot)
    table = win.param_table
    table_tab(qtbot, win)
    bar = table.horizontalScrollBar()
    assert bar.maximum() > 0  # the table is wider than its dock
    bar.setValue(bar.maximum())
    QtWidgets.QApplication.processEvents()
    assert table.columnViewportPosition(0) < 0  # the table's own column 0 scrolled away
    for row in (0, 3):
        y = table.rowViewportPosition(row) + table.rowHeight(row) // 2
        at = table.viewport().mapTo(table, QtCore.QPoint(6, y))
        shown = table.childAt(at)
        view = shown.parent()  # a view's viewport
        assert isinstance(view, QtWidgets.QTableView)
        idx = view.indexAt(view.viewport().mapFrom(table, at))
        assert idx.column() == 0 and idx.data() == table.item(row, 0).text()
    # walking left with the keys brings each cell out from under the phoneme column
    table.setFocus()
    table.setCurrentCell(2, table.columnCount() - 1)
    for _ in range(table.columnCount() - 2):
        qtbot.keyClick(table, QtCore.Qt.Key.Key_Left)
        rect = table.visualRect(table.currentIndex())
        assert rect.left() >= table.columnWidth(0) - 1, table.currentColumn()
    assert table.currentColumn() == 1


def test_copy_has_headers_and_phonemes_and_pastes_back_by_them(qtbot):
    win = make_window(qtbot)
    doc, table = win.doc, win.param_table
    ch = doc.channel
    table_tab(qtbot, win)
    rows = [table.row(table.cell_of(ph, "T")) for ph in ("B", "P")]
    table.clearSelection()
    for r in rows:
        for c in (1, 2):  # T and dt
            table.setCurrentCell(r, c, QtCore.QItemSelectionModel.SelectionFlag.Select)
    table.setFocus()
    qtbot.keyClick(table, QtCore.Qt.Key.Key_C, CTRL)
    text = QtWidgets.QApplication.clipboard().text()
    lines = text.rstrip("\n").split("\n")
    assert lines[0] == "phoneme\tT (mm)\tdt (ms)"
    first = sorted(("B", "P"), key=lambda n: rows[("B", "P").index(n)])
    for line, ph in zip(lines[1:], first, strict=True):
        name, t, dt = line.split("\t")
        assert name == ph
        assert float(t) == pytest.approx(doc.value(ph, ch, "T"))
        assert float(dt) == pytest.approx(doc.value(ph, ch, "dt") * 1000)
    before = {ph: (doc.value(ph, ch, "T"), doc.value(ph, ch, "dt")) for ph in ("B", "P")}
    for ph in ("B", "P"):
        table.set_values([(ph, "T", before[ph][0] + 2.0), (ph, "dt", before[ph][1] + 0.004)])
    # pasted anywhere, the copy goes back to its own phonemes and parameters
    table.setCurrentCell(0, 7)
    paste(qtbot, table, text)
    for ph in ("B", "P"):
        assert doc.value(ph, ch, "T") == pytest.approx(before[ph][0])
        assert doc.value(ph, ch, "dt") == pytest.approx(before[ph][1])


def shows_whole(widget: QtWidgets.QWidget, text: str) -> bool:
    room = widget.lineEdit().width() if isinstance(widget, QtWidgets.QAbstractSpinBox) \
        else widget.width()
    return widget.fontMetrics().horizontalAdvance(text) <= room


@pytest.mark.parametrize("q, c", [(0.6931471805599453 / 0.303, 1.0), (0.05, 0.7), (0.01, 0.3)])
def test_the_half_dominance_time_fits_beside_its_box(qtbot, q, c):
    """Before the fix "t\u00bd 303 ms" ran into the free column."""
    win = make_window(qtbot)
    win.panel.push_value("c_bw", c, None)
    win.panel.push_value("q_bw", q, None)
    QtWidgets.QApplication.processEvents()
    row = win.panel.rows["q_bw"]
    text = row.info.text()
    assert text.startswith("t\u00bd ")
    if q > 2:
        assert text == "t\u00bd 303 ms"
    assert shows_whole(row.info, text)
    assert row.info.geometry().right() < row.free.geometry().left()


def test_bounds_are_written_whole_without_trailing_zeros(qtbot):
    """Before the fix an upper bound of 10000 showed as "10000." cut off."""
    win = make_window(qtbot)
    row = win.panel.rows["q_bw"]
    win.panel.push_bound("q_bw", upper=10000.0)
    win.panel.push_bound("q_bw", lower=0.05)
    QtWidgets.QApplication.processEvents()
    assert win.doc.bound(win.doc.phoneme, win.doc.channel, "q_bw").upper == 10000.0
    assert row.upper.text() == "10000" and row.lower.text() == "0.05"
    for box in (row.upper, row.lower):
        assert shows_whole(box, box.text())
    dt = win.panel.rows["dt"]
    dt_lower = win.doc.bound(win.doc.phoneme, win.doc.channel, "dt").lower
    assert dt.lower.text() == f"{dt_lower * 1000:g}"
    # every box of the panel shows its whole text
    for r in win.panel.rows.values():
        for box in (r.spin, r.lower, r.upper):
            assert shows_whole(box, box.text()), (r.name, box.text())
    # a typed bound is read back in the box's unit: 250 ms is 0.25 s
    type_into(qtbot, dt.upper, "250", confirm=True)
    assert win.doc.bound(win.doc.phoneme, win.doc.channel, "dt").upper == pytest.approx(0.25)
    assert dt.upper.text() == "250"


def laptop_window(qtbot, width: int = 1366, height: int = 768):
    """The demo window opened on a laptop's screen, with no layout saved."""
    from gui.app import application
    from gui.document import Document
    from gui.main_window import MainWindow
    from tests.gui_support import hprc_recording, hprc_session, settle

    application()
    session = hprc_session()
    doc = Document(session, list(zip(session.recordings, [hprc_recording()], strict=True)))
    doc._reset_selection()
    win = MainWindow(doc, autosave=False)
    qtbot.addWidget(win)
    win.resize(width, height)
    win.show()
    qtbot.waitExposed(win)
    settle()
    return win


def side(win, key: str) -> QtWidgets.QDockWidget:
    return win.findChild(QtWidgets.QDockWidget, f"dock_{key}")


def panels(win) -> list[QtWidgets.QDockWidget]:
    return win.findChildren(QtWidgets.QDockWidget)


def test_at_1366x768_the_side_panels_tab_into_one_column_or_hide(qtbot):
    from tests.gui_support import settle

    win = make_window(qtbot)  # opened wide: a column of panels on each side
    win.resize(1366, 768)
    settle()
    assert win.dockWidgetArea(side(win, "recordings")) != win.dockWidgetArea(
        side(win, "parameters"))
    two_columns = win.plots.width()
    qtbot.keyClick(win, QtCore.Qt.Key.Key_T,
                   CTRL | QtCore.Qt.KeyboardModifier.ShiftModifier)  # View > Tab Side Panels
    settle()
    right = QtCore.Qt.DockWidgetArea.RightDockWidgetArea
    assert all(win.dockWidgetArea(d) == right for d in panels(win))
    assert {side(win, "table"), side(win, "recordings")} <= set(
        win.tabifiedDockWidgets(side(win, "parameters")))
    assert {side(win, "error"), side(win, "mouth")} <= set(
        win.tabifiedDockWidgets(side(win, "refinement")))
    tabbed = win.plots.width()
    assert tabbed > two_columns + 200 and tabbed > win.width() * 0.55
    # hidden, the plots take the whole width; shown again, the panels are where they were
    qtbot.keyClick(win, QtCore.Qt.Key.Key_P, CTRL | QtCore.Qt.KeyboardModifier.ShiftModifier)
    settle()
    assert not any(d.isVisible() for d in panels(win))
    assert not win.action_set["side_panels"].isChecked()
    assert win.centralWidget().width() >= win.width() - 4
    win.action_set["side_panels"].trigger()
    settle()
    assert all(d.isVisible() for d in panels(win))
    assert win.plots.width() == pytest.approx(tabbed, abs=4)
    # a panel the user closed stays closed when the panels are tabbed again
    side(win, "mouth").toggleViewAction().trigger()
    win.action_set["tab_side_panels"].trigger()
    settle()
    assert not side(win, "mouth").isVisible()
    assert side(win, "error").toggleViewAction().isChecked()


def test_a_laptop_window_opens_with_its_panels_as_tabs(qtbot):
    """Before the fix the side panels took 800 of 1366 px, the plots 554."""
    win = laptop_window(qtbot)
    assert win.width() == 1366
    assert win.plots.width() > 0.6 * win.width()
    assert len(win.tabifiedDockWidgets(side(win, "parameters"))) == 2
    wide = laptop_window(qtbot, 1700, 1000)  # a wide screen keeps a column on each side
    assert wide.dockWidgetArea(side(wide, "recordings")) == \
        QtCore.Qt.DockWidgetArea.LeftDockWidgetArea


def test_on_a_laptop_the_parameters_panel_shows_most_of_its_rows(qtbot):
    """Before, the Refinement panel's settings took the column's lower 55 % and the
    Parameters panel showed 3 of its 13 rows; now the settings fold and unfold by hand."""
    win = laptop_window(qtbot)
    panel = side(win, "parameters").widget()
    rows = win.panel.rows
    view = panel.rect()

    def shown(name: str) -> bool:
        spin = rows[name].spin
        box = QtCore.QRect(spin.mapTo(panel, QtCore.QPoint(0, 0)), spin.size())
        return view.contains(box)

    assert sum(shown(n) for n in rows) >= 9, [n for n in rows if shown(n)]
    settings = win.refinement.settings
    assert not settings.isVisible()
    qtbot.mouseClick(win.refinement.settings_btn, QtCore.Qt.MouseButton.LeftButton)
    assert settings.isVisible()


def test_side_panels_hidden_when_the_window_closed_come_back_with_the_action(qtbot):
    win = laptop_window(qtbot)
    win.action_set["side_panels"].trigger()
    assert not any(d.isVisible() for d in panels(win))
    assert win.close()
    again = laptop_window(qtbot)  # the layout saved on closing is restored
    assert not any(d.isVisible() for d in panels(again))
    assert not again.action_set["side_panels"].isChecked()
    again.action_set["side_panels"].trigger()
    QtWidgets.QApplication.processEvents()
    assert all(d.toggleViewAction().isChecked() for d in panels(again))
    assert side(again, "parameters").isVisible() and side(again, "refinement").isVisible()


def test_a_paste_whose_header_gives_another_unit_is_refused(qtbot):
    win = make_window(qtbot)
    doc, table = win.doc, win.param_table
    ch = doc.channel
    dt0 = doc.value("B", ch, "dt")
    paste(qtbot, table, "phoneme\tdt (s)\nB\t0.01\n")
    assert doc.value("B", ch, "dt") == dt0
    assert "column 'dt (s)': dt is in ms here" in win.status.currentMessage()
    paste(qtbot, table, "phoneme\tdt (ms)\nB\t10\n")
    assert doc.value("B", ch, "dt") == pytest.approx(0.01)


def test_a_value_typed_into_a_cell_that_the_model_refuses_says_why(qtbot):
    win = make_window(qtbot)
    doc, table = win.doc, win.param_table
    table_tab(qtbot, win)
    item = table.cell_of("B", "k_R")
    k0 = doc.value("B", doc.channel, "k_R")
    table.setCurrentItem(item)
    table.setFocus()
    qtbot.keyClick(table, QtCore.Qt.Key.Key_F2)  # edit the current cell
    editor = QtWidgets.QApplication.focusWidget()
    assert editor is not None and editor is not table
    qtbot.keyClick(editor, QtCore.Qt.Key.Key_A, CTRL)
    qtbot.keyClicks(editor, "5")
    qtbot.keyClick(editor, QtCore.Qt.Key.Key_Tab)  # leaves the cell: its value is set
    QtWidgets.QApplication.processEvents()
    assert doc.value("B", doc.channel, "k_R") == k0
    assert "k_R of B" in win.status.currentMessage()
    assert "out of range" in win.status.currentMessage()


def test_show_side_panels_opens_them_all_when_each_was_closed_by_hand(qtbot):
    win = make_window(qtbot)
    for d in panels(win):
        d.toggleViewAction().trigger()
    assert not any(d.isVisible() for d in panels(win))
    action = win.action_set["side_panels"]
    action.trigger()  # checked: the user hides them (nothing left to hide)
    action.trigger()  # and shows them
    QtWidgets.QApplication.processEvents()
    assert all(d.toggleViewAction().isChecked() for d in panels(win))
