"""The phonetician's view on the real recordings: acoustic panes, the time cursor and its
readout, playback, navigation, the parameter table, and the editing lock of a refinement."""

from __future__ import annotations

import numpy as np
import pytest
from PySide6 import QtCore, QtGui, QtWidgets

from core import acoustics, metrics
from tests.gui_support import (
    hprc_recording,
    make_window,
    mouse_drag,
    recording_cell,
    settle,
    view_to_widget,
)
from tests.paths import MOCHA
from tests.recordings import tiled_recording

pytestmark = pytest.mark.usefixtures("isolated_settings")


def test_spectrogram_of_a_span_covers_it_and_stays_within_8_khz():
    rec = hprc_recording()
    s = acoustics.spectrogram(rec.audio, rec.audio_rate, 0.0, len(rec.audio) / rec.audio_rate,
                              800)
    assert s.t0 == pytest.approx(0.0) and s.t1 == pytest.approx(len(rec.audio) / rec.audio_rate)
    assert s.db.shape[0] <= 800 and s.freqs.max() <= 8000.0
    assert s.db.max() == 0.0 and s.db.min() == -acoustics.DYNAMIC_RANGE_DB
    t, v = acoustics.waveform(rec.audio, rec.audio_rate, 0.5, 1.0, 300)
    seg = rec.audio[int(0.5 * rec.audio_rate):int(1.0 * rec.audio_rate)]
    assert v.max() == pytest.approx(seg.max()) and v.min() == pytest.approx(seg.min())
    assert len(t) <= 600


def test_acoustic_panes_show_the_audio_on_the_plots_time_axis(qtbot):
    win = make_window(qtbot)
    rec = win.doc.recording
    panes = win.plots.acoustic
    assert panes.has_audio()
    a, b = panes.image_extent()
    duration = len(rec.audio) / rec.audio_rate
    x0, x1 = win.plots.visible_span()
    assert a == pytest.approx(max(x0, 0.0), abs=2e-3)
    assert b == pytest.approx(min(x1, duration), abs=2e-3)
    # zoom in: the image is recomputed for the visible span only
    win.plots.plots["LO"].plot.getViewBox().zoom_time(1.0, 1.5)
    panes.recompute()
    assert panes.image_extent() == pytest.approx((1.0, 1.5), abs=2e-3)
    assert panes.wave_plot.getViewBox().viewRange()[0] == pytest.approx([1.0, 1.5])


def test_recording_without_audio_says_so_in_the_panes(qtbot):
    from core.loaders import load_recording
    from tests.paths import DATA

    ag = load_recording(DATA / "ag501" / "0021.pos")
    assert ag.audio is None
    win = make_window(qtbot, recordings=[ag])
    panes = win.plots.acoustic
    assert not panes.has_audio()
    assert "no audio" in panes.message.textItem.toPlainText()
    # zoomed away from the middle of the recording, the notes stay in view
    win.plots.plots["LO"].plot.getViewBox().setXRange(1.0, 2.0, padding=0)
    panes.recompute()
    for note, plot in ((panes.message, panes.spec_plot), (panes.note, panes.wave_plot)):
        (x0, x1), (y0, y1) = plot.getViewBox().viewRange()
        assert x0 < note.pos().x() < x1 and y0 <= note.pos().y() <= y1


def test_cursor_readout_is_the_recorded_and_model_value_at_the_cursor(qtbot):
    win = make_window(qtbot)
    doc = win.doc
    rec = doc.recording
    got = []
    doc.cursorMoved.connect(got.append)
    doc.set_cursor(1.234)
    doc.set_cursor(1.234)  # no move, no signal
    assert got == [1.234] and doc.cursor_time == 1.234
    k = int(np.argmin(np.abs(rec.times - 1.234)))
    for ch, (d, m) in win.readout.values.items():
        assert d == pytest.approx(rec.channels[ch][k])
        assert m == pytest.approx(metrics.predicted_channel(doc.preset, rec, ch)[k])
    assert "1.234 s" in win.readout.text()
    assert win.plots.cursor.value() == 1.234
    doc.set_cursor(99.0)  # clamped to the recording
    assert doc.cursor_time == pytest.approx(rec.end)


def test_the_cursor_is_one_line_down_the_stack_and_the_mouse_drags_it(qtbot):
    win = make_window(qtbot)
    doc, plots = win.doc, win.plots
    doc.set_cursor(1.0)
    settle()
    line = plots.cursor
    top = plots.acoustic.wave_plot.getViewBox().sceneBoundingRect()
    bottom = plots.plots["JO"].plot.getViewBox().sceneBoundingRect()
    r = line.sceneBoundingRect()
    assert r.top() <= top.top() + 1 and r.bottom() >= bottom.bottom() - 1  # every plot
    lo = plots.plots["LO"].plot
    x = lo.getViewBox().mapSceneToView(r.center()).x()
    assert x == pytest.approx(1.0, abs=0.01)
    # grab it over the LO plot and drag it 0.4 s later
    y = float(np.mean(lo.getViewBox().viewRange()[1]))
    mouse_drag(plots.viewport(), view_to_widget(plots, lo, 1.0, y),
               view_to_widget(plots, lo, 1.4, y))
    assert doc.cursor_time == pytest.approx(1.4, abs=0.02)
    assert line.value() == doc.cursor_time
    assert lo.getViewBox().mapSceneToView(line.sceneBoundingRect().center()).x() \
        == pytest.approx(doc.cursor_time, abs=0.01)
    # out of view, the line is hidden; a zoom back brings it
    lo.getViewBox().setXRange(2.0, 2.5, padding=0)
    assert not line.isVisible()
    lo.getViewBox().setXRange(1.0, 2.0, padding=0)
    assert line.isVisible()
    # a rebuild (a new recording set) leaves one line, not a second one
    doc.recordingsChanged.emit()
    settle()
    cursors = [i for i in plots.scene().items() if type(i).__name__ == "CursorLine"]
    assert cursors == [plots.cursor]


def test_playback_moves_the_cursor_from_one_clock(qtbot):
    win = make_window(qtbot)
    doc = win.doc
    ok, why = win.player.can_play(doc.recording)
    doc.set_cursor(0.5)
    win.play("cursor")
    assert win.clock.playing() and win.clock.with_audio == ok
    qtbot.waitUntil(lambda: doc.cursor_time > 0.75, timeout=3000)
    # the cursor is the clock's last tick: behind it by at most a few ticks
    assert 0.0 <= win.clock.position() - doc.cursor_time < 0.25
    win.play("cursor")  # again: stop
    assert not win.clock.playing()
    if not ok:
        assert why in win.action_set["audio_status"].text()


def test_wheel_zooms_time_only_and_double_click_zooms_to_a_phone(qtbot):
    win = make_window(qtbot)
    vb = win.plots.plots["LO"].plot.getViewBox()
    vb.y_manual = True  # as after a Ctrl+wheel: the value range is the user's
    (x0, x1), (y0, y1) = vb.viewRange()
    centre = vb.mapViewToScene(QtCore.QPointF(0.5 * (x0 + x1), 0.5 * (y0 + y1)))
    pos = win.plots.mapFromScene(centre)
    ev = QtGui.QWheelEvent(QtCore.QPointF(pos), QtCore.QPointF(win.plots.mapToGlobal(pos)),
                           QtCore.QPoint(), QtCore.QPoint(0, 240),
                           QtCore.Qt.MouseButton.NoButton, QtCore.Qt.KeyboardModifier.NoModifier,
                           QtCore.Qt.ScrollPhase.NoScrollPhase, False)
    QtWidgets.QApplication.sendEvent(win.plots.viewport(), ev)
    (a0, a1), (b0, b1) = vb.viewRange()
    assert a1 - a0 < 0.9 * (x1 - x0)
    assert (b0, b1) == pytest.approx((y0, y1))
    # otherwise the value range follows the data and the model in the new span
    vb.y_manual = False
    vb.fit_y()
    cp = win.plots.plots["LO"]
    inside = (cp.curves.times >= a0) & (cp.curves.times <= a1)
    top = max(np.nanmax(cp.curves.observed[inside]), cp.curves.model[inside].max())
    assert top < vb.viewRange()[1][1] < top + 0.2 * (vb.viewRange()[1][1] - vb.viewRange()[1][0])
    seg = win.doc.recording.phones[5]
    win.plots.zoom_to_segment(5)
    phones = win.doc.recording.phones
    assert vb.viewRange()[0] == pytest.approx([phones[4].start, phones[6].end])
    assert seg.start > phones[4].start


def test_a_pan_holds_the_value_range_while_the_curves_fill_it_and_refits_when_not(qtbot):
    from gui.navigation import HOLD_Y

    win = make_window(qtbot)
    cp = win.plots.plots["LO"]
    vb = cp.plot.getViewBox()
    vb.zoom_time(1.0, 1.4)  # an explicit zoom fits the values tightly
    fitted = vb.viewRange()[1]
    times = cp.curves.times

    step = float(times[1] - times[0])

    def extent(a, b):  # of the samples shown, and the one just outside each side
        inside = (times >= a - step) & (times <= b + step)
        return (min(np.nanmin(cp.curves.observed[inside]), cp.curves.model[inside].min()),
                max(np.nanmax(cp.curves.observed[inside]), cp.curves.model[inside].max()))

    # with a margin of half a target's cross at least: a cross at the extreme is whole
    from gui.navigation import CROSS_PAD_PX

    lo, hi = extent(1.0, 1.4)
    py = (fitted[1] - fitted[0]) / vb.height()
    assert (fitted[1] - hi) / py >= CROSS_PAD_PX - 0.5 and (lo - fitted[0]) / py >= (
        CROSS_PAD_PX - 0.5)
    # a small pan: what is shown still fills the range, which holds (no jitter)
    vb.setXRange(1.01, 1.41, padding=0)
    lo, hi = extent(1.01, 1.41)
    y0, y1 = vb.viewRange()[1]
    assert (y0, y1) == tuple(fitted)
    f0, f1 = vb._fitted_y(1.01, 1.41)  # what is shown and its margins
    assert y0 <= lo and hi <= y1 and f1 - f0 >= HOLD_Y * (y1 - y0)
    # a pan to where the curves leave the range (or fill too little of it): refitted, in the
    # same update as the time range, with the data and the model inside
    for a in np.arange(1.05, 2.4, 0.05):
        vb.setXRange(a, a + 0.4, padding=0)
        lo, hi = extent(a, a + 0.4)
        y0, y1 = vb.viewRange()[1]
        assert y0 <= lo and hi <= y1
        f0, f1 = vb._fitted_y(a, a + 0.4)
        assert f1 - f0 >= HOLD_Y * (y1 - y0) * 0.999
    assert vb.viewRange()[1] != fitted


def _far_from_crosses(cp, min_px: float = 20.0) -> tuple[float, float]:
    """A point of ``cp``'s plot (view coordinates) at least ``min_px`` from every cross."""
    item = cp.crosses.item
    px, py = item.pixelWidth(), item.pixelHeight()
    xs, ys = item.xs, item.ys
    (x0, x1), (y0, y1) = cp.plot.getViewBox().viewRange()
    grid = [(x, y) for x in np.linspace(x0, x1, 40)[5:-5] for y in np.linspace(y0, y1, 9)[2:-2]]
    return next((x, y) for x, y in grid
                if np.min(np.maximum(np.abs(xs - x) / px, np.abs(ys - y) / py)) > min_px)


def test_a_mouse_pan_moves_the_time_and_holds_the_values_and_a_rubber_band_fits_all(qtbot):
    win = make_window(qtbot)
    vbs = {ch: cp.plot.getViewBox() for ch, cp in win.plots.plots.items()}
    cp = win.plots.plots["LO"]
    vbs["LO"].zoom_time(1.0, 1.4)
    for vb in vbs.values():
        vb.fit_y()
    ys = {ch: tuple(vb.viewRange()[1]) for ch, vb in vbs.items()}
    start = view_to_widget(win.plots, cp.plot, *_far_from_crosses(cp))
    mouse_drag(win.plots.viewport(), start, start + QtCore.QPointF(-12, 8))
    (a0, a1), _ = vbs["LO"].viewRange()
    assert a0 > 1.0 and a1 - a0 == pytest.approx(0.4)  # the time moved, not the zoom
    # the plot under the mouse holds its values as the linked ones do (no vertical pan)
    held = [ch for ch, vb in vbs.items() if tuple(vb.viewRange()[1]) == ys[ch]]
    assert "LO" in held and len(held) >= 4
    # Shift+drag: a rubber band zooms every plot to its span, each fitted tightly
    b0 = view_to_widget(win.plots, cp.plot, a0 + 0.1, 0.0)
    b1 = view_to_widget(win.plots, cp.plot, a0 + 0.25, 0.0)
    y_mid = view_to_widget(win.plots, cp.plot, 0.0, float(np.mean(vbs["LO"].viewRange()[1])))
    b0.setY(y_mid.y())
    b1.setY(y_mid.y() + 5)
    mouse_drag(win.plots.viewport(), b0, b1, modifiers=QtCore.Qt.KeyboardModifier.ShiftModifier)
    span = vbs["LO"].viewRange()[0]
    assert span[1] - span[0] < 0.2
    for ch, vb in vbs.items():
        assert vb.viewRange()[0] == pytest.approx(span)
        assert tuple(vb.viewRange()[1]) == pytest.approx(vb._fitted_y(*span)), ch


def test_a_click_on_a_cross_leaves_the_values_free_to_follow(qtbot):
    win = make_window(qtbot)
    doc = win.doc
    cp = win.plots.plots["LO"]
    k = cp.curves.phonemes.index("ER")
    pos = cp.crosses.pos(k)
    at = view_to_widget(win.plots, cp.plot, pos.x(), pos.y())
    from tests.gui_support import send_mouse

    send_mouse(win.plots.viewport(), QtCore.QEvent.Type.MouseMove, at,
               QtCore.Qt.MouseButton.NoButton)
    send_mouse(win.plots.viewport(), QtCore.QEvent.Type.MouseButtonPress, at,
               QtCore.Qt.MouseButton.LeftButton)
    send_mouse(win.plots.viewport(), QtCore.QEvent.Type.MouseButtonRelease, at,
               QtCore.Qt.MouseButton.NoButton)
    QtWidgets.QApplication.processEvents()
    assert (doc.phoneme, doc.channel) == ("ER", "LO")  # the click selected it
    assert not cp.crosses.dragging
    doc.apply_params("ER", "LO", {"T": doc.value("ER", "LO", "T") + 40.0})
    top = float(np.max(cp.curves.model))
    # the value range followed the curve off the old range
    assert cp.plot.getViewBox().viewRange()[1][1] >= top


def test_only_the_dominances_reaching_into_the_view_are_drawn(qtbot):
    win = make_window(qtbot)
    cp = win.plots.plots["LO"]
    runs = int(np.isnan(cp.curves.dom_x).sum())
    assert int(np.isnan(cp.dominance.xData).sum()) == runs  # the whole recording: all
    vb = cp.plot.getViewBox()
    vb.setXRange(1.0, 1.3, padding=0)
    x = cp.dominance.xData
    shown = int(np.isnan(x).sum())
    assert 0 < shown < runs
    # every run drawn reaches into the view and its margins, and every run that reaches
    # into the view is drawn
    from gui.time_curve import InViewRuns

    margin = InViewRuns.MARGIN * 0.3
    pieces = np.split(x, np.flatnonzero(np.isnan(x)) + 1)
    assert all(np.nanmax(r) >= 1.0 - margin and np.nanmin(r) <= 1.3 + margin
               for r in pieces if np.isfinite(r).any())
    every = np.split(cp.curves.dom_x, np.flatnonzero(np.isnan(cp.curves.dom_x)) + 1)
    reach = sum(1 for r in every if np.isfinite(r).any()
                and np.nanmax(r) >= 1.0 and np.nanmin(r) <= 1.3)
    assert sum(1 for r in pieces if np.isfinite(r).any()) >= reach
    vb.setXRange(float(win.doc.recording.t0), float(win.doc.recording.end), padding=0)
    assert int(np.isnan(cp.dominance.xData).sum()) == runs


def _path_points(path: QtGui.QPainterPath) -> tuple[np.ndarray, np.ndarray]:
    pts = [path.elementAt(k) for k in range(path.elementCount())]
    return np.array([e.x for e in pts]), np.array([e.y for e in pts])


def test_a_long_recording_fills_the_view_and_its_curves_draw_what_the_view_needs(qtbot):
    from gui import time_curve

    win = make_window(qtbot)
    stack = win.plots
    heights = [cp.plot.getViewBox().height() for cp in stack.plots.values()]
    assert min(heights) > 30
    doc = win.doc
    long = tiled_recording(hprc_recording(), 12)  # 31 s; the title would name 96 words
    doc.reset(doc.session, [(doc.pairs[doc.current][0], long)])
    settle()
    # the plots keep the view's size: neither emptied and refilled to their minimum, nor
    # widened past the window by the title
    assert stack.ci.size().width() == pytest.approx(stack.viewport().width(), abs=1)
    assert stack.ci.size().height() == pytest.approx(stack.viewport().height(), abs=1)
    assert [cp.plot.getViewBox().height() for cp in stack.plots.values()] == pytest.approx(
        heights, abs=1)
    title = stack._title_plot.titleLabel
    assert "\u2026" in title.text and title.toolTip().count("PLANKS") == 12

    cp = stack.plots["LO"]
    vb, curve = cp.plot.getViewBox(), cp.observed
    y_all = long.channels["LO"]
    # the whole recording: downsampled to about two points a pixel, every peak kept
    x, y = _path_points(curve.path())
    assert len(x) <= time_curve.POINTS_PER_PX * vb.width() + 8 < len(y_all)
    assert y.max() == pytest.approx(np.nanmax(y_all)) and y.min() == pytest.approx(
        np.nanmin(y_all))
    # a 3 s view: every sample, the view and a margin; a small pan draws the same path
    vb.setXRange(10.0, 13.0, padding=0)
    path = curve.path()
    x, _ = _path_points(path)
    assert np.all(np.diff(x) > 0) and x[0] < 10.0 - 0.2 and x[-1] > 13.0 + 0.2
    t = long.times
    assert len(x) == int(np.count_nonzero((t >= x[0]) & (t <= x[-1])))
    vb.setXRange(10.1, 13.1, padding=0)
    assert curve.path() is path
    vb.setXRange(12.0, 15.0, padding=0)  # past the margin: a new path for the new view
    x, _ = _path_points(curve.path())
    assert x[0] < 12.0 and x[-1] > 15.0
    # every phoneme's dominances are drawn while their targets are: not over the whole
    # recording, whose hundreds of targets are too close; the selected phoneme's always
    settle()  # the crosses' item sees the new view once the plot repaints
    assert cp.dominance.isVisible() and cp.crosses.item.shown_indices().size
    vb.setXRange(float(long.t0), float(long.end), padding=0)
    settle()
    assert not cp.dominance.isVisible() and not cp.crosses.item.shown_indices().size
    assert cp.selected_dom.isVisible()
    stack.set_visibility(dominance=True)  # a toggle of the view keeps the rule
    assert not cp.dominance.isVisible()
    vb.setXRange(20.0, 23.0, padding=0)  # shown again, with the runs of its new view
    assert cp.dominance.isVisible()
    x = cp.dominance.xData
    assert np.nanmin(x) <= 20.0 and np.nanmax(x) >= 23.0


def test_a_drag_off_the_crosses_pans_and_a_hover_on_one_explains_it(qtbot):
    win = make_window(qtbot)
    doc = win.doc
    cp = win.plots.plots["LO"]
    vb = cp.plot.getViewBox()
    before = {k: (cp.crosses.pos(k).x(), cp.crosses.pos(k).y()) for k in range(cp.crosses.count)}
    (x0, x1), (y0, y1) = vb.viewRange()
    item = cp.crosses.item
    px, py = item.pixelWidth(), item.pixelHeight()
    far = _far_from_crosses(cp)
    assert item.cross_at(QtCore.QPointF(*far)) is None
    start = view_to_widget(win.plots, cp.plot, *far)
    mouse_drag(win.plots.viewport(), start, start + QtCore.QPointF(-60, 0))
    (a0, a1), _ = vb.viewRange()
    assert a0 > x0 + 50 * px * 0.5  # the view moved: dragging the background pans
    assert doc.undo_stack.count() == 0
    assert all((cp.crosses.pos(k).x(), cp.crosses.pos(k).y()) == before[k] for k in before)
    # hovering a cross shows its explanation
    k = cp.curves.phonemes.index("ER")
    assert item.cross_at(cp.crosses.pos(k)) == k
    assert item.cross_at(cp.crosses.pos(k) + QtCore.QPointF(4 * px, -4 * py)) == k
    import time

    from tests.gui_support import mouse_move_gap_s, send_mouse

    at = view_to_widget(win.plots, cp.plot, cp.crosses.pos(k).x(), cp.crosses.pos(k).y())
    time.sleep(mouse_move_gap_s())  # pyqtgraph drops a move this close to the last one
    send_mouse(win.plots.viewport(), QtCore.QEvent.Type.MouseMove, at,
               QtCore.Qt.MouseButton.NoButton)
    QtWidgets.QApplication.processEvents()
    assert item.toolTip() == cp.crosses.describe(k) and "ER on LO" in item.toolTip()


def test_parameter_table_edit_changes_the_model_and_undo_restores_it(qtbot):
    win = make_window(qtbot)
    doc = win.doc
    table = win.param_table
    before = doc.value("B", doc.channel, "T")
    curve = np.array(win.plots.plots[doc.channel].model.yData, copy=True)
    item = table.cell_of("B", "T")
    item.setData(QtCore.Qt.ItemDataRole.EditRole, before - 4.0)
    assert doc.value("B", doc.channel, "T") == before - 4.0
    assert not np.allclose(win.plots.plots[doc.channel].model.yData, curve)
    doc.undo_stack.undo()
    assert doc.value("B", doc.channel, "T") == before
    np.testing.assert_allclose(win.plots.plots[doc.channel].model.yData, curve)
    # copy out and paste back as a spreadsheet does: tab-separated, one undo step (dt in ms)
    table.setCurrentCell(table.row(table.cell_of("B", "T")), 1)
    n = table.paste_text("-7\t10\n")
    assert n == 2 and doc.value("B", doc.channel, "T") == -7.0
    assert doc.value("B", doc.channel, "dt") == pytest.approx(0.01)
    doc.undo_stack.undo()
    assert doc.value("B", doc.channel, "T") == before


def test_parameter_table_marks_free_values_on_a_bound_only(qtbot):
    win = make_window(qtbot)
    doc = win.doc
    table = win.param_table
    # the demo fixes a = 1, its upper bound, for every phoneme: by design, so not marked
    assert not doc.bound("B", doc.channel, "a").free
    assert table.cell_of("B", "a").background().style() == QtCore.Qt.BrushStyle.NoBrush
    b = doc.bound("B", doc.channel, "T")
    assert b.free
    table.cell_of("B", "T").setData(QtCore.Qt.ItemDataRole.EditRole, b.upper)
    item = table.cell_of("B", "T")
    assert item.background().style() != QtCore.Qt.BrushStyle.NoBrush
    assert "upper bound" in item.toolTip()


def test_value_outside_its_bounds_is_marked_with_what_the_refinement_does(qtbot):
    win = make_window(qtbot)
    doc = win.doc
    row = win.panel.rows["T"]
    b = doc.bound(doc.phoneme, doc.channel, "T")
    win.panel.push_value("T", b.upper + 5.0, None)
    assert row.spin.styleSheet()
    assert "starts from" in row.spin.toolTip()
    assert row.span == pytest.approx((b.lower, b.upper))


def test_target_outside_its_bounds_is_marked_on_its_cross_too(qtbot):
    from gui.plot_items import TARGET_OUT_SEL_PEN, TARGET_SEL_PEN

    win = make_window(qtbot)
    doc = win.doc
    ph, ch = doc.phoneme, doc.channel
    cp = win.plots.plots[ch]
    ks = [k for k, p in enumerate(cp.curves.phonemes) if p == ph]
    assert ks
    other = next(k for k, p in enumerate(cp.curves.phonemes) if p != ph)
    inside = doc.value(ph, ch, "T")
    b = doc.bound(ph, ch, "T")
    assert b.lower <= inside <= b.upper
    assert {cp.crosses.pen(k).color().name() for k in ks} == {TARGET_SEL_PEN.color().name()}
    spin = win.panel.rows["T"].spin
    spin.selectAll()
    qtbot.keyClicks(spin, f"{b.upper + 5.0:g}")
    qtbot.keyClick(spin, QtCore.Qt.Key.Key_Return)
    assert doc.value(ph, ch, "T") == pytest.approx(b.upper + 5.0)
    assert spin.styleSheet()  # the box is marked ...
    for k in ks:  # ... and so is every cross of the phoneme on the channel, in red
        assert cp.crosses.pen(k).color() == TARGET_OUT_SEL_PEN.color()
        assert cp.crosses.pen(k).widthF() == TARGET_OUT_SEL_PEN.widthF()
        assert "outside its bounds" in cp.crosses.describe(k)
        assert f"[{b.lower:.4g}, {b.upper:.4g}]" in cp.crosses.describe(k)
    assert cp.crosses.pen(other).color() != TARGET_OUT_SEL_PEN.color()
    assert "outside" not in cp.crosses.describe(other)
    # back inside: unmarked
    spin.selectAll()
    qtbot.keyClicks(spin, f"{inside:g}")
    qtbot.keyClick(spin, QtCore.Qt.Key.Key_Return)
    assert doc.value(ph, ch, "T") == pytest.approx(inside)
    assert not spin.styleSheet()
    for k in ks:
        assert cp.crosses.pen(k).color() == TARGET_SEL_PEN.color()
        assert "outside" not in cp.crosses.describe(k)
    # widening the bound over the value unmarks it too
    doc.undo_stack.undo()
    assert cp.crosses.pen(ks[0]).color() == TARGET_OUT_SEL_PEN.color()
    win.panel.push_bound("T", upper=b.upper + 10.0)
    assert cp.crosses.pen(ks[0]).color() == TARGET_SEL_PEN.color()


def test_edits_are_locked_while_a_refinement_runs(qtbot):
    """Before the fix an edit typed during a run was silently replaced on Accept."""
    win = make_window(qtbot)
    doc = win.doc
    before = doc.value(doc.phoneme, doc.channel, "T")
    doc.set_locked(True)  # what Refine does when it starts
    win.panel.rows["T"].spin.setValue(before + 3.0)
    win.param_table.set_values([(doc.phoneme, "T", before + 3.0)])
    assert doc.value(doc.phoneme, doc.channel, "T") == before
    assert not win.panel.isEnabled()
    assert "locked" in win.status.currentMessage()
    # the recording's role, fit span and speech rate are what the run was computed from
    panel = win.recordings
    assert not (panel.role.isEnabled() or panel.span.isEnabled() or panel.rate.isEnabled())
    doc.set_locked(False)
    assert win.panel.isEnabled()
    assert panel.role.isEnabled() and panel.span.isEnabled() and panel.rate.isEnabled()


def test_load_warnings_show_on_the_recording(qtbot):
    from core.loaders import load_recording

    mocha = load_recording(MOCHA)
    assert mocha.warnings
    win = make_window(qtbot, recordings=[mocha])
    tip = recording_cell(win.recordings, 0, "name", QtCore.Qt.ItemDataRole.ToolTipRole)
    icon = recording_cell(win.recordings, 0, "name", QtCore.Qt.ItemDataRole.DecorationRole)
    assert mocha.warnings[0] in tip and not icon.isNull()
    assert mocha.warnings[0] in win.status.currentMessage() or win.doc.recording is mocha


def test_plot_export_is_a_vector_figure_with_a_legend(qtbot, tmp_path):
    import re

    from gui.plot_export import OUTSIDE
    from gui.plot_items import TARGET_OUT_PEN

    win = make_window(qtbot)
    assert win.files.export_plot(tmp_path / "plot.svg")
    svg = (tmp_path / "plot.svg").read_text()
    assert "<image" not in svg and "clip-path" in svg and "recorded" in svg
    assert "dominance" in svg  # the T·D curves, as in the window
    # the phones as a tier over the plots: in order, those too narrow for their label left
    # out (they ran into each other), none over the top plot's title
    texts = re.findall(r"<!-- (.*?) -->", svg)
    row = [t for t in texts[texts.index("phones") + 1:texts.index("LO (mm)")]
           if not t.lstrip("−-").replace(".", "").isdigit()]  # not the LO plot's ticks
    phones = [ph.label for ph in win.doc.recording.phones]
    it = iter(phones)
    assert row and all(lab in it for lab in row)  # in order, each a phone of the span
    assert "UW1" in row and "DH" not in row  # 170 ms wide, and 30-40 ms
    assert OUTSIDE == TARGET_OUT_PEN.color().name()
    assert OUTSIDE not in svg and "outside their bounds" not in svg
    # a target pushed outside its bounds is red in the figure, as its cross in the window
    doc = win.doc
    b = doc.bound(doc.phoneme, doc.channel, "T")
    win.panel.push_value("T", b.upper + 5.0, None)
    cp = win.plots.plots[doc.channel]
    k = cp.curves.phonemes.index(doc.phoneme)
    assert cp.crosses.pen(k).color().name() == OUTSIDE
    assert win.files.export_plot(tmp_path / "outside.svg")
    svg = (tmp_path / "outside.svg").read_text()
    assert f"stroke: {OUTSIDE}" in svg and "targets outside their bounds" in svg
    assert win.files.export_plot(tmp_path / "plot.pdf")
    assert (tmp_path / "plot.pdf").read_bytes()[:5] == b"%PDF-"
    assert win.files.export_plot(tmp_path / "plot.png")


def test_a_target_above_the_value_range_is_a_triangle_on_the_top_edge(qtbot):
    from gui.plot_items import TARGET_PEN

    win = make_window(qtbot)
    cp = win.plots.plots["LO"]
    item, vb = cp.crosses.item, cp.plot.getViewBox()
    top = int(np.argmax(item.ys))
    second = float(np.sort(item.ys)[-2])
    assert second < item.ys[top]
    vb.y_manual = True  # as after Ctrl+wheel: the values stay where they are put
    vb.setYRange(float(item.ys.min()) - 1.0, 0.5 * (second + float(item.ys[top])), padding=0)
    settle()
    above, below = item.off_range()
    assert list(above) == [top] and not below.size
    assert top not in item.shown_indices()  # drawn as the triangle, not as a cross
    # the triangle is drawn in the targets' blue, on the top edge above the target's time
    (_, _), (_, y1) = vb.viewRange()
    py = item.pixelHeight()
    at = QtCore.QPointF(float(item.xs[top]), y1 - item.EDGE_PAD * py)
    pos = view_to_widget(win.plots, cp.plot, at.x(), at.y()).toPoint()
    image = win.plots.grab().toImage()
    colour = QtGui.QColor(image.pixel(pos))
    assert colour == TARGET_PEN.color()
    # it says what it is
    assert item.edge_at(at) == top
    assert "outside the shown range" in item.EDGE_TIP
    # the rest value is drawn as its dashed line in the plot's value range
    assert cp.backdrop.rest == pytest.approx(cp.curves.rest)
    # a target outside its bounds is a red triangle, as it would be a red cross
    doc = win.doc
    ph = cp.curves.phonemes[top]
    doc.select(ph, "LO")
    b = doc.bound(ph, "LO", "T")
    spin = win.panel.rows["T"].spin
    spin.setFocus()
    spin.selectAll()
    qtbot.keyClicks(spin, f"{b.upper + 5.0:g}")
    qtbot.keyClick(spin, QtCore.Qt.Key.Key_Return)
    settle()
    assert list(item.off_range()[0]) == [top]
    image = win.plots.grab().toImage()
    assert QtGui.QColor(image.pixel(pos)) == item.pen_of(top).color() != TARGET_PEN.color()


def test_a_target_dragged_far_past_the_plot_stops_at_the_largest_value(qtbot):
    win = make_window(qtbot)
    doc, cp = win.doc, win.plots.plots["LO"]
    item = cp.crosses.item
    k = next(j for j, ph in enumerate(cp.curves.phonemes) if ph != "#")
    ph = cp.curves.phonemes[k]
    steps = doc.undo_stack.count()
    # the cross's drag, as the mouse reports it, far above the plot
    item.sigDragged.emit(k, float(item.xs[k]), 1e7)
    item.sigFinished.emit(k)
    assert doc.value(ph, "LO", "T") == 1e4  # held at the largest target accepted
    assert doc.undo_stack.count() == steps + 1
    doc.undo_stack.undo()
    assert doc.value(ph, "LO", "T") < 1e3


def test_when_every_target_in_view_is_off_the_values_each_is_its_triangle(qtbot):
    from gui.plot_items import TARGET_PEN

    win = make_window(qtbot)
    cp = win.plots.plots["LO"]
    item, vb = cp.crosses.item, cp.plot.getViewBox()
    vb.zoom_time(1.0, 1.6)
    vb.y_manual = True
    vb.setYRange(float(item.ys.min()) - 30.0, float(item.ys.min()) - 20.0, padding=0)
    settle()
    above, below = item.off_range()
    in_time = np.flatnonzero((item.xs >= 1.0) & (item.xs <= 1.6))
    assert not item.shown_indices().size and not below.size
    assert set(in_time) <= set(above)
    (_, _), (_, y1) = vb.viewRange()
    k = int(in_time[0])
    at = view_to_widget(win.plots, cp.plot, float(item.xs[k]),
                        y1 - item.EDGE_PAD * item.pixelHeight()).toPoint()
    assert QtGui.QColor(win.plots.grab().toImage().pixel(at)) == TARGET_PEN.color()


def test_a_wide_pen_is_drawn_thin_at_offsets_with_its_dashes_kept_and_gaps_are_no_error(qtbot):
    from gui.plot_items import MODEL_PEN, PROPOSAL_PEN
    from gui.time_curve import TimeCurve, strokes

    thin, offsets = strokes(PROPOSAL_PEN)
    assert thin.widthF() == 1.0 and len(offsets) == 2
    # a dash as long in pixels as the wide pen's (Qt counts dashes in pen widths)
    assert thin.dashPattern() == pytest.approx(
        [d * PROPOSAL_PEN.widthF() for d in PROPOSAL_PEN.dashPattern()])
    assert strokes(MODEL_PEN)[0].style() == QtCore.Qt.PenStyle.SolidLine
    curve = TimeCurve(MODEL_PEN)
    curve.setData([np.nan, np.nan], [np.nan, 1.0])  # nothing but gaps: nothing to draw
    assert curve.boundingRect().isEmpty()


def test_a_pan_leaves_the_value_axes_alone_and_the_backdrop_draws_their_edge(qtbot):
    from gui.plot_items import BACKGROUND, BAND_B

    win = make_window(qtbot)
    plots = win.plots
    settle()
    shown = [cp.plot for cp in plots.plots.values()] + plots.acoustic.plots
    for p in shown:
        # Qt repaints what a pan dirties widened by 2 px; the axis must lie outside that,
        # or each frame of a pan repaints every axis
        axis, vb = p.getAxis("left"), p.getViewBox()
        a = axis.mapRectToScene(axis.boundingRect())
        assert a.right() + 2 < vb.sceneBoundingRect().left() - 2
    cp = plots.plots["LO"]
    vb = cp.plot.getViewBox()
    image = plots.grab().toImage()
    box = plots.mapFromScene(vb.sceneBoundingRect()).boundingRect()
    ratio = image.devicePixelRatio()
    # the axis's line: dark down the plot's left edge
    col = [QtGui.QColor(image.pixel(int(box.left() * ratio), int(y * ratio))).value()
           for y in range(box.top() + 2, box.bottom() - 2)]
    assert max(col) < 200
    # a tick mark at each major tick value, pointing into the plot
    (_, _), (y0, y1) = vb.viewRange()
    major = cp.backdrop.axis.tick_levels(y0, y1, vb.height())[0]
    assert major.size >= 2
    tick = view_to_widget(plots, cp.plot, vb.viewRange()[0][0], float(major[1]))
    mark = min(QtGui.QColor(image.pixel(int((tick.x() + 2) * ratio), int((tick.y() + dy) * ratio)))
               .value() for dy in (-1, 0, 1))  # within a pixel: the view maps to whole ones
    assert mark < 200
    # an odd phone's band: its shade over the plot's background
    rec = win.doc.recording
    k = next(i for i, s in enumerate(rec.phones) if i % 2 == 1 and s.end - s.start > 0.05
             and not cp.bands.selected[i])
    seg = rec.phones[k]
    x = view_to_widget(plots, cp.plot, 0.5 * (seg.start + seg.end), y0).x()
    shade = round(BACKGROUND.red() * (1 - BAND_B.alphaF()))
    column = [QtGui.QColor(image.pixel(int(x * ratio), int(y * ratio))).getRgb()[:3]
              for y in range(box.top() + 2, box.bottom() - 2)]
    # most of the column (what the curves and grid lines leave) is the band's grey
    grey = [c for c in column if max(abs(v - shade) for v in c) <= 3]
    assert len(grey) > 0.5 * len(column), (shade, column[:5])


def test_the_time_axis_labels_the_ticks_pyqtgraphs_axis_would_and_draws_them(qtbot):
    import pyqtgraph as pg

    win = make_window(qtbot, recordings=[tiled_recording(hprc_recording(), 4, audio=True)])
    plots = win.plots
    cp = list(plots.plots.values())[-1]
    axis = cp.plot.getAxis("bottom")
    vb = plots.plots["LO"].plot.getViewBox()
    for span in [(0.0, win.doc.recording.end), (3.0, 5.0), (3.31, 3.42), (0.0, 0.9)]:
        vb.setXRange(*span, padding=0)
        settle()
        ticks, labels = axis.layout()
        # pyqtgraph's own bottom axis, for the same range and geometry
        picture = QtGui.QPicture()
        painter = QtGui.QPainter(picture)
        _, tick_specs, text_specs = pg.AxisItem.generateDrawSpecs(axis, painter)
        painter.end()
        assert [s for _, s in labels] == [text for _, _, text in text_specs], span
        for (rect, _), (want, _, _) in zip(labels, text_specs, strict=True):
            assert rect.center().x() == pytest.approx(want.center().x(), abs=0.5)
        assert sorted(np.concatenate(ticks)) == pytest.approx(
            sorted(p1.x() for _, p1, _ in tick_specs), abs=1e-6)
        # each label is drawn: dark pixels in its rect on screen
        image = plots.grab().toImage()
        ratio = image.devicePixelRatio()
        for rect, text in labels:
            r = axis.mapRectToScene(rect)
            box = plots.mapFromScene(r).boundingRect()
            dark = [QtGui.QColor(image.pixel(int(x * ratio), int(y * ratio))).value()
                    for x in range(box.left(), box.right()) for y in range(box.top(), box.bottom())]
            assert min(dark) < 120, (span, text)


def test_hovering_the_rest_line_explains_it(qtbot):
    import time

    from tests.gui_support import mouse_move_gap_s, send_mouse

    win = make_window(qtbot)
    settle()
    cp = win.plots.plots["LO"]
    rest = cp.backdrop.rest
    (x0, x1), (y0, y1) = cp.plot.getViewBox().viewRange()
    assert rest is not None and y0 < rest < y1
    x = x0 + 0.37 * (x1 - x0)
    tips = []
    for y in (rest, rest + 0.3 * (y1 - y0)):  # on the line, then well off it
        time.sleep(mouse_move_gap_s())
        send_mouse(win.plots.viewport(), QtCore.QEvent.Type.MouseMove,
                   view_to_widget(win.plots, cp.plot, x, y), QtCore.Qt.MouseButton.NoButton)
        QtWidgets.QApplication.processEvents()
        tips.append(cp.backdrop.toolTip())
    assert tips[0].startswith("rest value of the channel") and f"{rest:.2f}" in tips[0]
    assert tips[1] == ""


def test_the_crosses_follow_a_zoom_before_the_plot_is_repainted(qtbot):
    win = make_window(qtbot)
    settle()
    cp = win.plots.plots["LO"]
    item = cp.crosses.item
    everything = item.shown_indices()
    vb = cp.plot.getViewBox()
    vb.zoom_time(1.0, 1.6)  # no events processed: the plot is not repainted yet
    shown = item.shown_indices()
    assert 0 < shown.size < everything.size
    _, px, _ = item.view_scale()
    assert px == pytest.approx(0.6 / vb.width())
    xs = item.xs[shown]
    assert xs.min() >= 1.0 - item.REACH * px and xs.max() <= 1.6 + item.REACH * px
    k = int(shown[0])  # and the mouse finds a cross where it now is
    assert item.cross_at(item.pos_of(k)) == k


def test_zooming_out_and_panning_stay_on_the_recording(qtbot):
    win = make_window(qtbot)
    rec = win.doc.recording
    vb = win.plots.plots["LO"].plot.getViewBox()
    pos = win.plots.mapFromScene(vb.sceneBoundingRect().center())

    def wheel(steps: int) -> None:
        for _ in range(abs(steps)):
            ev = QtGui.QWheelEvent(QtCore.QPointF(pos), QtCore.QPointF(win.plots.mapToGlobal(pos)),
                                   QtCore.QPoint(), QtCore.QPoint(0, -120 if steps < 0 else 120),
                                   QtCore.Qt.MouseButton.NoButton,
                                   QtCore.Qt.KeyboardModifier.NoModifier,
                                   QtCore.Qt.ScrollPhase.NoScrollPhase, False)
            QtWidgets.QApplication.sendEvent(win.plots.viewport(), ev)

    wheel(-30)  # thirty steps out
    (a0, a1), _ = vb.viewRange()
    margin = win.plots.TIME_MARGIN * rec.duration
    assert a0 >= rec.t0 - margin - 1e-9 and a1 <= rec.end + margin + 1e-9
    assert a1 - a0 > 0.9 * rec.duration  # all of it in view
    wheel(60)  # and in, as far as it goes: a few milliseconds, not nothing
    (a0, a1), _ = vb.viewRange()
    assert a1 - a0 == pytest.approx(win.plots.MIN_SPAN_S, rel=0.05)
    # the other plots and the panes keep to the same limits
    for p in win.plots.acoustic.plots:
        assert p.getViewBox().viewRange()[0] == pytest.approx([a0, a1])


def _column_darkness(plots, plot, x: float, y0: float, y1: float) -> int:
    """The darkest pixel (0 black .. 255 white) of the screen columns at time ``x`` of
    ``plot`` (within a pixel: the view maps to whole pixels) between the values y0 and
    y1."""
    image = plots.grab().toImage()
    ratio = image.devicePixelRatio()
    a, b = (view_to_widget(plots, plot, x, y) for y in (y0, y1))
    col = int(round(a.x() * ratio))
    rows = range(int(min(a.y(), b.y()) * ratio) + 2, int(max(a.y(), b.y()) * ratio) - 2)
    return min(QtGui.QColor(image.pixel(c, r)).value() for r in rows
               for c in range(col - 1, col + 2))


def test_the_tiers_draw_both_ends_of_a_word_and_a_label_zoomed_into_its_segment(qtbot):
    from core.loaders import load_recording
    from tests.paths import DATA

    ag = load_recording(DATA / "ag501" / "0021.pos")  # two words, apart
    win = make_window(qtbot, recordings=[ag])
    settle()
    panes = win.plots.acoustic
    word = ag.words[0]
    # the end of the first word is a boundary (it is no other word's start); between the
    # words, none
    assert _column_darkness(win.plots, panes.tier_plot, word.start, 1.1, 1.9) < 100
    assert _column_darkness(win.plots, panes.tier_plot, word.end, 1.1, 1.9) < 100
    assert _column_darkness(win.plots, panes.tier_plot, 0.5 * (word.end + ag.words[1].start),
                            1.1, 1.9) > 200
    # zoomed to 7 ms inside a phone of the HPRC sentence: its label, mid-view
    win = make_window(qtbot)
    settle()
    panes = win.plots.acoustic
    seg = next(s for s in win.doc.recording.phones if s.label == "AA1")
    mid = seg.start + 0.0085  # near its start: the segment's centre is far out of view
    assert seg.end - seg.start > 0.05
    win.plots.plots["LO"].plot.getViewBox().setXRange(mid - 0.0035, mid + 0.0035, padding=0)
    settle()
    image = win.plots.grab().toImage()
    ratio = image.devicePixelRatio()
    centre = view_to_widget(win.plots, panes.tier_plot, mid, 0.5)
    dark = [QtGui.QColor(image.pixel(int((centre.x() + dx) * ratio),
                                     int((centre.y() + dy) * ratio))).value()
            for dx in range(-12, 13) for dy in range(-5, 6)]
    assert min(dark) < 100  # the text "AA1" is there
