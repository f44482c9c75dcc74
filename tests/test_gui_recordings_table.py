"""The Recordings panel as a table of 500 rows: filter by name, speaker or role, sort by
any column, the speaker typed in the table (undoable), the RMSE of each recording under the
current values (not recomputed on every slider step); in the window, the plots on the
selected row.

On the real HPRC and MOCHA sentences, each referenced 250 times (the loaded recordings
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
from tests.paths import MOCHA  # noqa: E402

pytestmark = pytest.mark.usefixtures("isolated_settings")
ROWS = 500


def _session(rows):
    """``rows`` references alternating HPRC and MOCHA (every tenth one validates), HPRC's
    spoken by F01 and M02 in turn, MOCHA's by none; and the recordings, in that order."""
    hprc, mocha = hprc_recording(), mocha_recording()
    session = Session.new(demo_preset())
    recs = []
    for k in range(rows):
        rec = hprc if k % 2 == 0 else mocha
        speaker = None if rec is mocha else ("F01" if k % 4 == 0 else "M02")
        session.add(RecordingRef(rec.path.as_posix(), id=f"{k:03d}_{rec.path.name}",
                                 speaker=speaker, role="validate" if k % 10 == 9 else "fit"))
        recs.append(rec)
    return session, recs


def _big_panel(qtbot):
    """The Recordings panel alone on a document of :data:`ROWS` recordings, shown at the
    width of its side panel (the window's other panels have benchmarks of their own)."""
    from gui.document import Document
    from gui.recordings_panel import RecordingsPanel

    session, recs = _session(ROWS)
    doc = Document(session, list(zip(session.recordings, recs, strict=True)))
    panel = RecordingsPanel(doc)
    qtbot.addWidget(panel)
    panel.resize(340, 600)
    panel.show()
    qtbot.waitExposed(panel)
    return doc, panel


def _shown(panel, column):
    return [recording_cell(panel, r, column) for r in range(panel.proxy.rowCount())]


def _pooled_rmse(preset, rec, channels):
    """The RMSE over the frames of ``channels`` from core.metrics' per-channel figures."""
    errs = [e for e in metrics.recording_errors(preset, rec, channels).values() if e.n]
    n = sum(e.n for e in errs)
    return math.sqrt(sum(e.n * e.rmse_mm ** 2 for e in errs) / n)


def test_the_filter_box_keeps_the_rows_naming_its_text(qtbot):
    doc, panel = _big_panel(qtbot)
    assert panel.proxy.rowCount() == ROWS
    qtbot.keyClicks(panel.filter, "m02")
    assert panel.proxy.rowCount() == ROWS // 4
    assert set(_shown(panel, "speaker")) == {"M02"}
    # the selected recording (the first, F01's) is filtered out: the first shown is selected
    assert doc.current == 2 and panel.table.currentIndex().row() == 0
    click_recording(qtbot, panel, 3)
    assert doc.current == 4 * 3 + 2
    # a role: the validate rows of MOCHA (every tenth row, odd)
    panel.filter.clear()
    qtbot.keyClicks(panel.filter, "valid")
    assert set(_shown(panel, "role")) == {"validate"} and panel.proxy.rowCount() == ROWS // 10
    assert set(_shown(panel, "name")) == {MOCHA.name}
    click_recording(qtbot, panel, 2)
    assert doc.current == 29
    panel.filter.clear()
    assert panel.proxy.rowCount() == ROWS and panel.row_of(29) == 29
    assert panel.table.currentIndex().row() == 29  # the selected recording stays selected


def test_the_plots_show_the_recording_selected_in_the_filtered_table(qtbot):
    session, recs = _session(6)
    win = make_window(qtbot, recordings=recs, session=session)
    panel = win.recordings
    qtbot.keyClicks(panel.filter, "fsew")
    assert _shown(panel, "name") == [MOCHA.name] * 3
    click_recording(qtbot, panel, 1)
    assert win.doc.current == 3 and win.doc.recording is mocha_recording()
    np.testing.assert_array_equal(win.plots.plots["LO"].observed.yData,
                                  mocha_recording().channels["LO"])
    panel.filter.clear()
    click_recording(qtbot, panel, 4)
    np.testing.assert_array_equal(win.plots.plots["LO"].observed.yData,
                                  hprc_recording().channels["LO"])


def test_a_header_click_sorts_by_that_column_then_back_to_the_sessions_order(qtbot):
    doc, panel = _big_panel(qtbot)
    click_recording(qtbot, panel, 1)  # a MOCHA row: its RMSE is not HPRC's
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
    assert panel.table.currentIndex().row() == panel.row_of(doc.current) != doc.current
    qtbot.mouseClick(header.viewport(), QtCore.Qt.MouseButton.LeftButton,
                     pos=QtCore.QPoint(header.sectionViewportPosition(col) + 5, 5))
    assert _shown(panel, "name") == [rec.path.name for rec in doc.recordings]


def test_a_speaker_typed_in_the_table_is_stored_in_the_session_and_undoable(qtbot):
    doc, panel = _big_panel(qtbot)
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
    from gui.commands import SetParam

    doc, panel = _big_panel(qtbot)
    model = panel.model
    hprc = hprc_recording()
    channels = doc.fit_channels()
    qtbot.waitUntil(lambda: model.computed > 0)  # the rows shown, painted
    before = float(recording_cell(panel, 0, "RMSE"))
    assert before == pytest.approx(_pooled_rmse(doc.preset, hprc, channels), abs=0.006)
    computed = model.computed
    assert computed < 60  # only the rows shown (and not 500)
    # the steps of a slider drag, each drawn: the column is left as it was (a longer rest
    # than the window's, so that a slow step on a busy machine is no rest)
    model.rmse_timer.setInterval(1500)
    start = doc.value("AH", "LO", "T")
    for k in range(1, 9):
        doc.undo_stack.push(SetParam(doc, "AH", "LO", "T", start + k - 1, start + k,
                                     stroke=1))
        QtWidgets.QApplication.processEvents()
        assert model.computed == computed
    assert float(recording_cell(panel, 0, "RMSE")) == before
    qtbot.waitUntil(lambda: model.computed > computed, timeout=20_000)
    assert model.computed - computed < 60
    after = float(recording_cell(panel, 0, "RMSE"))
    assert after != before
    assert after == pytest.approx(_pooled_rmse(doc.preset, hprc, channels), abs=0.006)


def test_a_speaker_typed_in_the_table_shares_the_speakers_rest_at_once(qtbot):
    """Typing a recording's speaker gives it, and the speaker's other recordings, the
    speaker's shared rest at once (not only when the session is opened again); undoing it
    gives each its own rest back."""
    from core.speakers import speaker_rest
    from gui.document import Document
    from gui.recordings_panel import RecordingsPanel

    hprc, mocha = hprc_recording(), mocha_recording()
    session = Session.new(demo_preset())
    session.add(RecordingRef(hprc.path.as_posix(), id="a", speaker="S1"))
    session.add(RecordingRef(mocha.path.as_posix(), id="b"))
    doc = Document(session, list(zip(session.recordings, [hprc, mocha], strict=True)))
    panel = RecordingsPanel(doc)
    qtbot.addWidget(panel)
    panel.resize(340, 300)
    panel.show()
    qtbot.waitExposed(panel)
    own = [dict(r.rest) for r in doc.recordings]
    shared = speaker_rest([hprc, mocha])
    moved = [c for c in shared if c in own[0] and c in own[1]
             and abs(own[0][c] - own[1][c]) > 0.1]
    assert moved  # the two readers rest differently on some channel
    changes = []
    doc.changed.connect(lambda *a: changes.append(a))
    row = panel.row_of(1)
    rect = panel.table.visualRect(panel.proxy.index(row, 1))
    for click in (qtbot.mouseClick, qtbot.mouseDClick):
        click(panel.table.viewport(), QtCore.Qt.MouseButton.LeftButton, pos=rect.center())
    editor = panel.table.findChild(QtWidgets.QLineEdit)
    qtbot.keyClicks(editor, "S1")
    qtbot.keyClick(editor, QtCore.Qt.Key.Key_Return)
    qtbot.waitUntil(lambda: doc.session.recordings[1].speaker == "S1", timeout=3000)
    assert changes  # the curves and figures follow
    for k in (0, 1):
        for c in moved:
            assert doc.recordings[k].rest[c] == pytest.approx(shared[c])
    doc.undo_stack.undo()
    for k in (0, 1):
        for c in moved:
            assert doc.recordings[k].rest[c] == pytest.approx(own[k][c])
