"""The Recordings panel as a table of many rows: filter by name, speaker or role, sort by
any column, the speaker typed in the table (undoable), the RMSE of each recording under the
current values (not recomputed on every slider step), the plots on the selected row.

On the real HPRC and MOCHA sentences, each referenced 60 times (the loaded recordings
shared read-only), HPRC's rows spoken by F01 and M02, MOCHA's by none."""

from __future__ import annotations

import math

import numpy as np
import pytest

pytest.importorskip("PySide6")
pytest.importorskip("pytestqt")

from PySide6 import QtCore, QtWidgets  # noqa: E402

from core import metrics  # noqa: E402
from core.session import RecordingRef, Session  # noqa: E402
from tests.gui_support import (  # noqa: E402
    click_recording,
    demo_preset,
    hprc_recording,
    make_window,
    mocha_recording,
    recording_cell,
)

pytestmark = pytest.mark.usefixtures("isolated_settings")
ROWS = 120  # the benchmark (bench/recordings_table.py) takes 500


def _big_window(qtbot):
    hprc, mocha = hprc_recording(), mocha_recording()
    session = Session.new(demo_preset())
    recs = []
    for k in range(ROWS):
        rec = hprc if k % 2 == 0 else mocha
        speaker = None if rec is mocha else ("F01" if k % 4 == 0 else "M02")
        session.add(RecordingRef(rec.path.as_posix(), id=f"{k:03d}_{rec.path.name}",
                                 speaker=speaker, role="validate" if k % 10 == 9 else "fit"))
        recs.append(rec)
    win = make_window(qtbot, recordings=recs, session=session)
    return win, win.recordings


def _shown(panel, column):
    return [recording_cell(panel, r, column) for r in range(panel.proxy.rowCount())]


def _pooled_rmse(preset, rec, channels):
    """The RMSE over the frames of ``channels`` from core.metrics' per-channel figures."""
    errs = [e for e in metrics.recording_errors(preset, rec, channels).values() if e.n]
    n = sum(e.n for e in errs)
    return math.sqrt(sum(e.n * e.rmse_mm ** 2 for e in errs) / n)


def test_the_filter_box_keeps_the_rows_naming_its_text_and_the_plots_follow_a_click(qtbot):
    win, panel = _big_window(qtbot)
    assert panel.proxy.rowCount() == ROWS
    qtbot.keyClicks(panel.filter, "m02")
    assert panel.proxy.rowCount() == ROWS // 4
    assert set(_shown(panel, "speaker")) == {"M02"}
    click_recording(qtbot, panel, 3)
    picked = panel.proxy.mapToSource(panel.proxy.index(3, 0)).row()
    assert picked == 4 * 3 + 2 and win.doc.current == picked
    np.testing.assert_array_equal(win.plots.plots["LO"].observed.yData,
                                  hprc_recording().channels["LO"])
    # a role: the validate rows of MOCHA (every tenth row, odd)
    panel.filter.clear()
    qtbot.keyClicks(panel.filter, "valid")
    assert set(_shown(panel, "role")) == {"validate"} and panel.proxy.rowCount() == ROWS // 10
    click_recording(qtbot, panel, 0)
    assert win.doc.current == 9 and "LO" in win.plots.plots
    np.testing.assert_array_equal(win.plots.plots["LO"].observed.yData,
                                  mocha_recording().channels["LO"])
    panel.filter.clear()
    assert panel.proxy.rowCount() == ROWS and panel.row_of(9) == 9


def test_a_header_click_sorts_by_that_column_then_back_to_the_sessions_order(qtbot):
    win, panel = _big_window(qtbot)
    header = panel.table.horizontalHeader()
    from gui.recordings_model import COLUMNS

    col = COLUMNS.index("RMSE")
    qtbot.mouseClick(header.viewport(), QtCore.Qt.MouseButton.LeftButton,
                     pos=QtCore.QPoint(header.sectionViewportPosition(col) + 5, 5))
    values = [float(v) for v in _shown(panel, "RMSE")]
    assert values == sorted(values) and values[0] < values[-1]
    qtbot.mouseClick(header.viewport(), QtCore.Qt.MouseButton.LeftButton,
                     pos=QtCore.QPoint(header.sectionViewportPosition(col) + 5, 5))
    assert [float(v) for v in _shown(panel, "RMSE")] == sorted(values, reverse=True)
    # the selected recording stays selected, wherever its row went
    current = win.doc.current
    assert panel.table.currentIndex().row() == panel.row_of(current)
    qtbot.mouseClick(header.viewport(), QtCore.Qt.MouseButton.LeftButton,
                     pos=QtCore.QPoint(header.sectionViewportPosition(col) + 5, 5))
    assert _shown(panel, "name") == [rec.path.name for rec in win.doc.recordings]


def test_a_speaker_typed_in_the_table_is_stored_in_the_session_and_undoable(qtbot):
    win, panel = _big_window(qtbot)
    doc = win.doc
    steps = doc.undo_stack.count()
    table = panel.table
    rect = table.visualRect(panel.proxy.index(1, 1))
    for click in (qtbot.mouseClick, qtbot.mouseDClick):  # a double-click: press, release, ...
        click(table.viewport(), QtCore.Qt.MouseButton.LeftButton, pos=rect.center())
    editor = table.findChild(QtWidgets.QLineEdit)
    assert editor is not None and table.state() == table.State.EditingState
    qtbot.keyClicks(editor, "fsew0")
    qtbot.keyClick(editor, QtCore.Qt.Key.Key_Return)  # the table commits it queued
    qtbot.waitUntil(lambda: doc.session.recordings[1].speaker == "fsew0", timeout=3000)
    assert recording_cell(panel, 1, "speaker") == "fsew0"
    assert doc.undo_stack.count() == steps + 1
    doc.undo_stack.undo()
    assert doc.session.recordings[1].speaker is None
    assert recording_cell(panel, 1, "speaker") == "\u2013"


def test_the_rmse_column_waits_for_the_values_to_rest_then_follows_them(qtbot):
    win, panel = _big_window(qtbot)
    doc, model = win.doc, panel.model
    hprc = hprc_recording()
    channels = doc.fit_channels()
    qtbot.waitUntil(lambda: model.computed > 0)  # the rows shown, painted
    before = float(recording_cell(panel, 0, "RMSE"))
    assert before == pytest.approx(_pooled_rmse(doc.preset, hprc, channels), abs=0.006)
    computed = model.computed
    assert computed < 60  # only the rows shown (and not 500)
    spin = win.panel.rows["T"].spin
    doc.select("AH", "LO")
    start = spin.value()
    # steps of a drag, each drawn: the column is left as it was (a longer rest than the
    # window's, so that a slow step on a busy machine is no rest)
    model.rmse_timer.setInterval(4000)
    for k in range(1, 9):
        spin.setValue(start + k)
        QtWidgets.QApplication.processEvents()
        assert model.computed == computed
    assert float(recording_cell(panel, 0, "RMSE")) == before
    qtbot.waitUntil(lambda: model.computed > computed, timeout=20_000)
    after = float(recording_cell(panel, 0, "RMSE"))
    assert after != before
    assert after == pytest.approx(_pooled_rmse(doc.preset, hprc, channels), abs=0.006)
