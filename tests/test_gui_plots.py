"""The channel plots as a user meets them: taking a target cross and panning beside one, the
layout of a small screen, the legend and the exported figure."""

from __future__ import annotations

import time

import numpy as np
import pytest
from PySide6 import QtCore, QtGui, QtWidgets

from tests.gui_support import (
    hprc_recording,
    make_window,
    mouse_drag,
    mouse_move_gap_s,
    send_mouse,
    settle,
    view_to_widget,
)
from tests.recordings import tiled_recording

pytestmark = pytest.mark.usefixtures("isolated_settings")


def _dense_window(qtbot):
    """The window on the real sentence tiled to 33 s, the view on 5 s of it: crosses a
    dozen pixels apart."""
    win = make_window(qtbot)
    doc = win.doc
    doc.reset(doc.session, [(doc.pairs[doc.current][0], tiled_recording(hprc_recording(), 13))])
    settle()
    win.plots.plots["LO"].plot.getViewBox().zoom_time(12.0, 17.0)
    settle()
    return win


def _beside_a_cross(cp, gap_px: float) -> tuple[int, QtCore.QPointF]:
    """A cross in view and the point ``gap_px`` to its right, farther than the cross's size
    from every cross."""
    item = cp.crosses.item
    px, py = item.pixelWidth(), item.pixelHeight()
    (x0, x1), (y0, y1) = cp.plot.getViewBox().viewRange()
    for k in item.shown_indices().tolist():
        p = item.pos_of(k) + QtCore.QPointF(gap_px * px, 0)
        if not (x0 < p.x() < x1 and y0 + 15 * py < p.y() < y1 - 15 * py):
            continue
        d = np.maximum(np.abs(item.xs - p.x()) / px, np.abs(item.ys - p.y()) / py)
        if d.min() > item.SIZE / 2 + 1:
            return k, p
    raise AssertionError("no cross with room beside it")


def test_a_press_beside_a_cross_pans_and_a_press_on_a_hovered_cross_drags_it(qtbot):
    win = _dense_window(qtbot)
    doc = win.doc
    cp = win.plots.plots["LO"]
    vb = cp.plot.getViewBox()
    item = cp.crosses.item
    spacing = vb.width() / item.shown_indices().size
    assert spacing < 20  # dense: the crosses are a dozen pixels apart
    values = {(ph, ch): (doc.value(ph, ch, "T"), doc.value(ph, ch, "dt"))
              for ph in set(cp.curves.phonemes) for ch in win.plots.plots}
    # a press 9 px beside a cross (within what used to take it) and a drag pan the view
    k, beside = _beside_a_cross(cp, 9.0)
    start = view_to_widget(win.plots, cp.plot, beside.x(), beside.y())
    (x0, x1), _ = vb.viewRange()
    mouse_drag(win.plots.viewport(), start, start + QtCore.QPointF(-80, 0))
    (a0, a1), _ = vb.viewRange()
    assert a0 - x0 == pytest.approx(80 * (x1 - x0) / vb.width(), rel=0.1)  # it panned
    assert a1 - a0 == pytest.approx(x1 - x0)
    assert not cp.crosses.dragging and doc.undo_stack.count() == 0
    assert {key: (doc.value(*key, "T"), doc.value(*key, "dt")) for key in values} == values
    settle()
    # the pointer on a cross highlights it; a press there and a drag move its target
    k = int(item.shown_indices()[len(item.shown_indices()) // 2])
    ph = cp.curves.phonemes[k]
    pos = item.pos_of(k)
    on = view_to_widget(win.plots, cp.plot, pos.x(), pos.y())
    time.sleep(mouse_move_gap_s())
    send_mouse(win.plots.viewport(), QtCore.QEvent.Type.MouseMove, on,
               QtCore.Qt.MouseButton.NoButton)
    QtWidgets.QApplication.processEvents()
    assert item._hover == k
    T0 = doc.value(ph, "LO", "T")
    (x0, x1), _ = vb.viewRange()
    mouse_drag(win.plots.viewport(), on, on + QtCore.QPointF(0, -30))
    assert doc.value(ph, "LO", "T") == pytest.approx(T0 + 30 * item.pixelHeight(), rel=0.15)
    assert vb.viewRange()[0] == pytest.approx([x0, x1])  # no pan
    assert doc.undo_stack.count() == 1 and (doc.phoneme, doc.channel) == (ph, "LO")


def test_the_gap_between_a_crosss_arms_is_beside_it_and_its_strokes_are_on_it(qtbot):
    """Before, a cross's whole 13 px square took a press: 6 px right of its centre, in the
    empty gap between its arms, a pan dragged the target instead."""
    win = make_window(qtbot)
    doc = win.doc
    cp = win.plots.plots["LO"]
    vb = cp.plot.getViewBox()
    item = cp.crosses.item
    px, py = item.pixelWidth(), item.pixelHeight()
    (x0, x1), (y0, y1) = vb.viewRange()
    for k in item.shown_indices().tolist():  # a cross with no other within twice its size
        c = item.pos_of(k)
        d = np.maximum(np.abs(item.xs - c.x()) / px, np.abs(item.ys - c.y()) / py)
        d[k] = np.inf
        if d.min() > 2 * item.SIZE and x0 < c.x() < x1 and y0 + 20 * py < c.y() < y1 - 20 * py:
            break
    else:
        raise AssertionError("no cross with room around it")

    def hover(dx_px: float, dy_px: float) -> QtCore.QPointF:
        at = view_to_widget(win.plots, cp.plot, c.x() + dx_px * px, c.y() + dy_px * py)
        time.sleep(mouse_move_gap_s())
        send_mouse(win.plots.viewport(), QtCore.QEvent.Type.MouseMove, at,
                   QtCore.Qt.MouseButton.NoButton)
        QtWidgets.QApplication.processEvents()
        return at

    for gap in ((6, 0), (0, 6), (-6, 0), (0, -6)):  # the gaps between the arms
        at = hover(*gap)
        assert item._hover is None, gap
    (a0, a1), _ = vb.viewRange()
    mouse_drag(win.plots.viewport(), at, at + QtCore.QPointF(-60, 0))
    assert vb.viewRange()[0][0] > a0 and doc.undo_stack.count() == 0  # it panned
    settle()
    c = item.pos_of(k)
    (x0, x1), _ = vb.viewRange()
    on = hover(4, 4)  # on an arm, 4 px out along its stroke
    assert item._hover == k
    ph = cp.curves.phonemes[k]
    T0 = doc.value(ph, "LO", "T")
    mouse_drag(win.plots.viewport(), on, on + QtCore.QPointF(0, -30))
    assert doc.value(ph, "LO", "T") == pytest.approx(T0 + 30 * py, rel=0.15)
    assert vb.viewRange()[0] == pytest.approx([x0, x1]) and doc.undo_stack.count() == 1


def test_the_legend_names_every_colour_a_cross_is_drawn_in_the_hover_included(qtbot):
    from gui.plot_items import TARGET_HOVER_PEN
    from gui.targets import target_pen

    win = make_window(qtbot)
    key = next(lab for lab in win.findChildren(QtWidgets.QLabel) if "recorded" in lab.text())
    entries: dict[str, list[str]] = {}  # colour -> its entries' texts
    for span in key.text().split("<span style='color:")[1:]:
        colour, rest = span.split("'>", 1)
        entries.setdefault(colour, []).append(rest.split("</span>")[0].replace("&nbsp;", " "))
    # the pens a cross is drawn with: in each state, and under the pointer
    pens = [target_pen(sel, out) for sel in (False, True) for out in (False, True)]
    for pen in pens + [TARGET_HOVER_PEN]:
        texts = entries.get(pen.color().name(), [])
        assert any("\u2716" in t for t in texts), (pen.color().name(), entries)
    hover = entries[TARGET_HOVER_PEN.color().name()]
    assert any("pointer" in t and "drag" in t for t in hover)
    # and a cross under the pointer is drawn in that colour
    cp = win.plots.plots["LO"]
    k = cp.curves.phonemes.index("ER")
    pos = cp.crosses.pos(k)
    time.sleep(mouse_move_gap_s())
    send_mouse(win.plots.viewport(), QtCore.QEvent.Type.MouseMove,
               view_to_widget(win.plots, cp.plot, pos.x(), pos.y()),
               QtCore.Qt.MouseButton.NoButton)
    QtWidgets.QApplication.processEvents()
    image = win.plots.grab().toImage()
    at = view_to_widget(win.plots, cp.plot, pos.x(), pos.y()).toPoint()
    colours = {image.pixelColor(at.x() + dx, at.y() + dy).name()
               for dx in range(-3, 4) for dy in range(-3, 4)}
    assert TARGET_HOVER_PEN.color().name() in colours


def test_the_exported_figure_has_the_word_tier_over_the_phone_tier(qtbot, tmp_path):
    import matplotlib

    win = make_window(qtbot)
    rec = win.doc.recording
    words = [w.label for w in rec.words if w.label.strip()]
    assert "BIRCH" in words
    win.plots.plots["LO"].plot.getViewBox().zoom_time(0.0, 1.4)  # the words in view only
    out = tmp_path / "figure.svg"
    with matplotlib.rc_context({"svg.fonttype": "none"}):  # the text as text, to read it
        assert win.files.export_plot(out)
    svg = out.read_text()
    assert ">words<" in svg and ">phones<" in svg
    shown = [w.label for w in rec.words if w.label.strip() and w.start < 1.4]
    for label in shown:  # every word in the span, once each time it is said there
        assert svg.count(f">{label}<") >= shown.count(label), label
    assert ">PLANKS<" not in svg  # said after the span
    # the words' tier is above the phones' one, BIRCH in the words' row
    import re

    y = {label: float(m.group(1)) for label in ("words", "phones", "BIRCH")
         for m in [re.search(rf'y="([-\d.]+)"[^>]*>{label}<', svg)]}
    assert y["words"] < y["phones"] and y["BIRCH"] == pytest.approx(y["words"], abs=1)


def _shown_at(win, width: int, height: int) -> None:
    win.resize(width, height)
    for _ in range(3):
        settle()


def test_at_1366_by_768_every_plot_is_readable_or_the_stack_scrolls_and_a_resize_keeps_the_span(
        qtbot):
    win = make_window(qtbot)
    stack = win.plots
    MIN_PLOT_PX = 80
    _shown_at(win, 1366, 768)
    assert (win.width(), win.height()) == (1366, 768)
    area = stack.parentWidget()  # the scroll area around the stack, if any
    while area is not None and not isinstance(area, QtWidgets.QScrollArea):
        area = area.parentWidget()
    scrolls = area is not None and area.verticalScrollBar().maximum() > 0
    heights = {ch: cp.plot.getViewBox().height() for ch, cp in stack.plots.items()}
    assert len(heights) == 7
    assert min(heights.values()) >= MIN_PLOT_PX or scrolls, heights
    assert min(heights.values()) >= MIN_PLOT_PX  # here the plots do not fit: they scroll
    assert scrolls and stack.height() > area.viewport().height()
    # the value axes carry their units; the panes above keep their room
    for ch, cp in stack.plots.items():
        assert cp.plot.getAxis("left").labelText == f"{ch} (mm)"
    assert all(p.getViewBox().height() >= 30 for p in stack.acoustic.plots)
    # scrolled to the bottom, the time axis is there, under the last plot
    area.verticalScrollBar().setValue(area.verticalScrollBar().maximum())
    settle()
    last = list(stack.plots.values())[-1].plot
    axis = last.getAxis("bottom")
    bottom = stack.mapTo(area.viewport(), stack.mapFromScene(
        axis.sceneBoundingRect().bottomLeft().toPoint()))
    assert axis.isVisible() and 0 < bottom.y() <= area.viewport().height()
    # resizes keep the view's time span: the whole recording, then a zoom
    rec = win.doc.recording
    span = stack.visible_span()
    assert span[0] <= rec.t0 and span[1] >= rec.end
    for size in ((1600, 1000), (1037, 684), (1366, 768)):
        _shown_at(win, *size)
        assert stack.visible_span() == pytest.approx(span), size
    stack.plots["LO"].plot.getViewBox().zoom_time(1.0, 1.6)
    for size in ((1600, 1000), (1366, 768)):
        _shown_at(win, *size)
        assert stack.visible_span() == pytest.approx((1.0, 1.6)), size
        for cp in stack.plots.values():
            assert cp.plot.getViewBox().viewRange()[0] == pytest.approx([1.0, 1.6])


def _time_axis_drawn(axis) -> tuple[list, list]:
    """What the time axis draws (its cached tick paths, as x per level, and its labels) and
    what its layout makes afresh, for the same state."""
    marks, labels = axis._drawn(axis.mapRectFromParent(axis.geometry()))
    ticks, want = axis.layout()
    drawn_x = [[path.elementAt(i).x for i in range(0, path.elementCount(), 2)]
               for path in marks]
    assert len(drawn_x) == len(ticks)
    for got, xs in zip(drawn_x, ticks, strict=True):
        assert got == pytest.approx(list(xs), abs=1e-6)
    assert [(r.getRect(), s) for r, s in labels] == [(r.getRect(), s) for r, s in want]
    return drawn_x, [(r.getRect(), s) for r, s in labels]


def test_the_time_axis_draws_anew_whatever_changes_what_it_draws(qtbot):
    """The time axis keeps its ticks and labels between paints: a range, an overlap rule, a
    size, a label fill limit, a font, a tick spacing or density, a unit changed, it draws
    what its layout makes for the new state (each change here changes it)."""
    win = make_window(qtbot)
    _shown_at(win, 1366, 768)
    axis = list(win.plots.plots.values())[-1].plot.getAxis("bottom")
    vb = win.plots.plots["LO"].plot.getViewBox()
    big = QtGui.QFont()
    big.setPointSizeF(big.pointSizeF() * 2)
    changes = [
        ("range", lambda: vb.setXRange(0.6, 1.4, padding=0)),  # major ticks at the ends
        # the labels may reach 15 px past the ends: those of the ticks at the ends are drawn
        ("overlap", lambda: axis.setStyle(hideOverlappingLabels=False)),
        ("width", lambda: _shown_at(win, 1100, 768)),
        ("fill", lambda: axis.setStyle(textFillLimits=[(0, 5.0)])),  # every level labelled
        ("font", lambda: axis.setStyle(tickFont=big)),
        ("spacing", lambda: axis.setTickSpacing(0.2, 0.05)),
        ("automatic spacing", lambda: axis.setTickSpacing()),
        ("density", lambda: axis.setTickDensity(3.0)),
        ("short range", lambda: vb.setXRange(0.6, 0.64, padding=0)),
        # a unit and pyqtgraph's SI prefix (the window's axes have none): the values in ms
        ("units", lambda: (axis.enableAutoSIPrefix(True), axis.setLabel("time", units="s"))),
    ]
    before = _time_axis_drawn(axis)
    for name, change in changes:
        change()
        settle()
        after = _time_axis_drawn(axis)
        assert after != before, name
        before = after


def test_a_window_made_narrower_shows_its_plots_whole(qtbot):
    """Before, the title cut to the old width held the plots at it: opened at 1600 px and
    narrowed to 1366, the plots were laid out 610 px wide in a 518 px view, their right
    part (the end of the recording) cut off."""
    win = make_window(qtbot)
    stack = win.plots
    _shown_at(win, 1600, 1000)
    for size in ((1366, 768), (1200, 768)):
        _shown_at(win, *size)
        room = stack.viewport().width()
        assert stack.ci.geometry().width() <= room + 0.5, size
        for ch, cp in stack.plots.items():
            right = stack.mapFromScene(cp.plot.getViewBox().sceneBoundingRect().topRight())
            assert right.x() <= room, (size, ch)


def test_at_1366_by_768_the_mouth_preview_draws_the_mouths_large_enough_to_read(qtbot):
    win = make_window(qtbot)
    _shown_at(win, 1366, 768)
    mouth = win.mouth
    assert mouth.isVisible()
    for view in (mouth.model_view, mouth.data_view):
        # the lips from the front at least 30 px high, the profiles' 12
        assert view.lips.sceneBoundingRect().height() >= 30
        assert view.upper.sceneBoundingRect().height() >= 12
        assert view.frontal.height() >= 50 and view.profile.height() >= 60
    # what the views are is written in them
    names = [item.text() for item in mouth.view.scene().items()
             if isinstance(item, QtWidgets.QGraphicsSimpleTextItem)]
    assert "front" in names and any(n.startswith("side") for n in names)


def test_a_hovered_cross_is_taken_by_a_drag_whose_first_move_leaves_the_plot(qtbot):
    win = make_window(qtbot)
    doc = win.doc
    cp = win.plots.plots["LO"]
    item = cp.crosses.item
    vb = cp.plot.getViewBox()
    # the highest cross: dragged up, the first move is past the plot's top edge
    ks = item.shown_indices()
    k = int(ks[np.argmax(item.ys[ks])])
    ph = cp.curves.phonemes[k]
    pos = item.pos_of(k)
    on = view_to_widget(win.plots, cp.plot, pos.x(), pos.y())
    top = view_to_widget(win.plots, cp.plot, pos.x(), vb.viewRange()[1][1]).y()
    assert on.y() - top < 40
    T0 = doc.value(ph, "LO", "T")
    mouse_drag(win.plots.viewport(), on, on + QtCore.QPointF(0, -40), steps=1)  # a flick
    assert doc.value(ph, "LO", "T") > T0 + 1.0
    assert doc.undo_stack.count() == 1


def test_acoustic_panes_of_a_closed_window_do_not_recompute(qtbot):
    """A window closed while its acoustic panes' recompute timer ran: when the timer fired,
    their deleted view box raised in the Qt event loop (seen between two GUI tests)."""
    import shiboken6

    class Unowned:  # a window the test deletes itself, not pytest-qt at its end
        addWidget = staticmethod(lambda w: None)  # noqa: N815 (pytest-qt's name)
        waitExposed = staticmethod(qtbot.waitExposed)  # noqa: N815

    win = make_window(Unowned())
    panes = win.plots.acoustic
    assert panes is not None and panes.has_audio()
    panes._timer.start()
    win.close()
    shiboken6.delete(win)  # the window and its scene are gone, the panes' object is not
    assert not shiboken6.isValid(panes.spec_plot)
    panes._when_idle()  # the timer firing now: nothing happens, nothing raises
