"""A boundary drag redraws every channel from one computation: the curves of all channels
computed together are those computed one channel at a time, number for number; what the
plots show mid-drag and after the release is the full recompute of the labels then; the
crosses keep saying which targets lie outside their bounds."""

from __future__ import annotations

import dataclasses

import numpy as np
import pytest
from PySide6 import QtCore, QtWidgets

from core import kinematics, metrics, model
from core.bounds import ParamBound
from core.label_edits import PHONES
from gui.curves import channel_curves, channels_curves
from gui.targets import target_pen
from gui.time_curve import InViewRuns, TimeCurve
from tests.gui_support import make_window, mouse_drag, settle, view_to_widget


@pytest.fixture(autouse=True)
def _settings(isolated_settings):
    return isolated_settings


def _same(a: object, b: object) -> None:
    """Two ChannelCurves equal field by field (arrays exactly, NaNs where NaNs are)."""
    for f in dataclasses.fields(a):
        x, y = getattr(a, f.name), getattr(b, f.name)
        if isinstance(x, np.ndarray) or isinstance(y, np.ndarray):
            assert x is not None and y is not None, f.name
            assert np.array_equal(x, y, equal_nan=True), f.name
        else:
            assert x == y, f.name


def test_all_channels_at_once_equal_one_at_a_time(hprc_session, hprc_recording):
    preset, rec = hprc_session.preset, hprc_recording
    chans = list(rec.channels)
    assert len(chans) > 2
    selected = preset.name_of(rec.phones[4].label)
    for kw in ({"selected": selected}, {"selected": selected, "with_rd": False},
               {"preset_only": True, "offset": 0.25}):
        together = channels_curves(preset, rec, chans, **kw)
        assert list(together) == chans
        for ch in chans:
            _same(together[ch], channel_curves(preset, rec, ch, **kw))
    # the model's components of (channels, n) parameters are each channel's own
    start = np.asarray([s.start for s in rec.phones])
    end = np.asarray([s.end for s in rec.phones])
    labels = [s.label for s in rec.phones]
    rate = metrics.recording_rate(rec, preset)
    p = preset.channels_segment_params(labels, chans, rate)
    comp = model.components(rec.times, start, end, p, preset.variant)
    for k, ch in enumerate(chans):
        one = model.components(rec.times, start, end, preset.segment_params(labels, ch, rate),
                               preset.variant)
        for name in ("D", "R", "S", "RD", "log_w", "t_i", "h_bw", "h_fw", "F"):
            assert np.array_equal(comp[name][k], one[name]), (ch, name)


def test_moved_boundaries_recompute_only_their_segments_and_match_a_full_recompute(
        hprc_session, hprc_recording):
    from core.label_edits import Tiers, move_boundary

    preset, rec = hprc_session.preset, hprc_recording
    chans = list(rec.channels)
    cache: dict = {}
    channels_curves(preset, rec, chans, selected="AH", cache=cache)
    tiers = Tiers.of(rec)
    calls, rows = [], []
    real = model.log_weight_terms

    def counting(xp, tau, *a, **k):  # noqa: ANN001, ANN002, ANN003
        calls.append(tau.shape[0])
        return real(xp, tau, *a, **k)

    model.log_weight_terms = counting
    try:
        for j, dx in ((3, 0.012), (3, -0.02), (10, 0.015)):  # as a drag's previews
            t = tiers.boundaries(PHONES)[1:-1][j]
            tiers = move_boundary(tiers, PHONES, t, t + dx, clamp=True)
            moved = tiers.apply(rec)
            got = channels_curves(preset, moved, chans, selected="AH", cache=cache)
            # a boundary moves the targets of the two phones around it (and the extents
            # of their neighbours up to the next blocking phone), not all of them
            assert 0 < calls[-1] < len(chans) * len(rec.phones)
            rows.append(calls[-1])
            for ch in chans:
                want = channel_curves(preset, moved, ch, selected="AH")
                for name in ("model", "dom_x", "dom_y", "rd_y", "sel_x", "sel_y", "t_i"):
                    a, b = getattr(got[ch], name), getattr(want, name)
                    assert a.shape == b.shape, (ch, name)
                    assert np.allclose(a, b, rtol=0, atol=1e-12, equal_nan=True), (ch, name)
        assert min(rows) <= 3 * len(chans)  # the last: two phones' on each channel
        # the same labels again: nothing to compute but F
        channels_curves(preset, moved, chans, selected="AH", cache=cache)
        assert calls[-1] == 0
    finally:
        model.log_weight_terms = real


def test_in_view_runs_span_each_run(hprc_session, hprc_recording):
    c = channel_curves(hprc_session.preset, hprc_recording, "LO")
    runs = InViewRuns(TimeCurve(QtCore.Qt.GlobalColor.black))
    runs.set_data(c.dom_x, c.dom_y, (float(c.times[0]), float(c.times[-1])))
    pieces = [p for p in np.split(c.dom_x, np.flatnonzero(np.isnan(c.dom_x))) if
              np.isfinite(p).any()]
    assert len(pieces) == len(runs._lo) > 5
    assert np.array_equal(runs._lo, [np.nanmin(p) for p in pieces])
    assert np.array_equal(runs._hi, [np.nanmax(p) for p in pieces])


def test_a_drag_shows_the_full_recompute_mid_drag_and_after(qtbot):
    win = make_window(qtbot)
    doc = win.doc
    x = doc.recording.phones[4].start
    for cp in win.plots.plots.values():
        cp.plot.getViewBox().setXRange(0.1, 0.8, padding=0)
    settle()
    # one phoneme's target outside its bounds: its crosses are drawn red, and stay so
    ph = doc.preset.name_of(doc.recording.phones[4].label)
    T = doc.value(ph, "LO", "T")
    doc.apply_bound(ph, "LO", "T", ParamBound(T + 1.0, T + 2.0, True))
    lo = win.plots.plots["LO"]
    out = [k for k, p in enumerate(lo.curves.phonemes) if p == ph]
    selected = [p == doc.phoneme for p in lo.curves.phonemes]
    assert all(lo.crosses.pen(k) == target_pen(selected[k], True) for k in out)

    modes = QtWidgets.QGraphicsView.ViewportUpdateMode
    before = win.plots.viewportUpdateMode()

    def full_recompute(k: int) -> None:
        rec = doc.recording
        # mid-drag the view repaints one rectangle around what changed; after, as before
        assert win.plots.viewportUpdateMode() == (
            modes.BoundingRectViewportUpdate if k >= 0 else before)
        for ch, cp in win.plots.plots.items():
            c = channel_curves(doc.preset, rec, ch, selected=doc.phoneme, with_rd=cp.show_rd)
            # mid-drag the unchanged segments' curves are reused: the same to 1e-12 mm
            # (after the release, exactly: every curve computed afresh)
            exact = k < 0
            for a, b in ((cp.model.yData, c.model), (cp.crosses.item.xs, c.t_i),
                         (cp.runs["dominance"].x, c.dom_x), (cp.runs["dominance"].y, c.dom_y)):
                assert a.shape == b.shape, (k, ch)
                assert (np.array_equal(a, b, equal_nan=True) if exact else
                        np.allclose(a, b, rtol=0, atol=1e-12, equal_nan=True)), (k, ch)
        assert all(lo.crosses.pen(j) == target_pen(selected[j], True) for j in out)
        seen.append(rec.phones[4].start)

    seen: list[float] = []
    plot = win.plots.acoustic.tier_plot
    start = view_to_widget(win.plots, plot, x, 0.5)
    mouse_drag(win.plots.viewport(), start, start + QtCore.QPointF(30, 0), steps=5,
               between=full_recompute, modifiers=QtCore.Qt.KeyboardModifier.ShiftModifier)
    assert len(set(seen)) == 5 and seen[0] > x  # it moved at every step
    full_recompute(-1)  # released: one undo step, drawn as a full recompute
    assert doc.undo_stack.count() == 1 and doc.recording.phones[4].start == seen[-1]
    # the tiers measure each label once; a renamed segment is measured anew
    tiers_item = win.plots.labels.item
    assert win.plots.labels.rename(PHONES, 4, "ERRR")
    for _, _, labels, widths in tiers_item.rows:
        assert list(widths) == [tiers_item._fm.horizontalAdvance(lab) for lab in labels]
    assert "ERRR" in tiers_item.rows[0][2]
    doc.undo_stack.undo()
    # a bound changed after the drag: the crosses follow it (nothing stale kept)
    doc.apply_bound(ph, "LO", "T", ParamBound(T - 1.0, T + 1.0, True))
    assert all(lo.crosses.pen(k) == target_pen(selected[k], False) for k in out)


def _drawn_as_recomputed(win) -> None:
    """Every channel plot shows the full recompute of the document's labels, exactly."""
    doc = win.doc
    for ch, cp in win.plots.plots.items():
        c = channel_curves(doc.preset, doc.recording, ch, selected=doc.phoneme,
                           with_rd=cp.show_rd)
        for a, b in ((cp.model.yData, c.model), (cp.crosses.item.xs, c.t_i),
                     (cp.runs["dominance"].x, c.dom_x), (cp.runs["dominance"].y, c.dom_y),
                     (cp.bands.starts, [s.start for s in doc.recording.phones])):
            assert np.array_equal(a, b, equal_nan=True), ch


def test_a_release_draws_the_plots_once_as_do_its_undo_and_redo(qtbot, monkeypatch):
    win = make_window(qtbot)
    doc = win.doc
    x = doc.recording.phones[4].start
    settle()
    models = {cp.model: ch for ch, cp in win.plots.plots.items()}
    drawn: list[str] = []  # the channel plots whose model curve was set, in order
    computed: list[int] = []  # the model's evaluations (of every channel at once or one)
    set_data, components = TimeCurve.setData, model.components

    def counting_set(self, *a, **k):  # noqa: ANN001, ANN002, ANN003
        if self in models:
            drawn.append(models[self])
        return set_data(self, *a, **k)

    def counting_components(*a, **k):  # noqa: ANN002, ANN003
        computed.append(1)
        return components(*a, **k)

    monkeypatch.setattr(TimeCurve, "setData", counting_set)
    monkeypatch.setattr(model, "components", counting_components)

    def before_release(k: int) -> None:
        assert drawn and computed  # each move draws the preview
        if k == 5:
            drawn.clear()
            computed.clear()

    plot = win.plots.acoustic.tier_plot
    start = view_to_widget(win.plots, plot, x, 0.5)
    mouse_drag(win.plots.viewport(), start, start + QtCore.QPointF(30, 0), steps=5,
               between=before_release, modifiers=QtCore.Qt.KeyboardModifier.ShiftModifier)
    assert doc.undo_stack.count() == 1 and doc.recording.phones[4].start > x
    # released: the curves of every channel computed once and each plot drawn once
    assert sorted(drawn) == sorted(models.values()) and len(computed) == 1
    _drawn_as_recomputed(win)
    for step in (doc.undo_stack.undo, doc.undo_stack.redo):
        drawn.clear()
        computed.clear()
        step()
        assert sorted(drawn) == sorted(models.values()) and len(computed) == 1
        _drawn_as_recomputed(win)
    doc.undo_stack.undo()
    assert doc.recording.phones[4].start == x
    _drawn_as_recomputed(win)


def test_the_velocity_lanes_follow_a_boundary_mid_drag(qtbot):
    win = make_window(qtbot)
    doc = win.doc
    win.action_set["show_velocity"].trigger()
    settle()
    x = doc.recording.phones[4].start
    plot = win.plots.acoustic.tier_plot
    start = view_to_widget(win.plots, plot, x, 0.5)
    seen: list[float] = []

    def lanes_follow(k: int) -> None:  # noqa: ARG001
        rec = doc.recording
        seen.append(rec.phones[4].start)
        for ch, lanes in win.plots.lanes.items():
            _, v, _ = kinematics.model_kinematics(doc.preset, rec, ch)
            assert np.array_equal(lanes.model["v"].yData, v), ch

    mouse_drag(win.plots.viewport(), start, start + QtCore.QPointF(30, 0), steps=3,
               between=lanes_follow, modifiers=QtCore.Qt.KeyboardModifier.ShiftModifier)
    assert len(set(seen)) == 3 and seen[0] > x
    lanes_follow(0)
