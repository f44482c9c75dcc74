"""The tuning GUI, driven through its real widgets (offscreen) on the real HPRC recording
under the HPRC demo session: targets, sliders, undo, refinement, files and error dialogs.

Synthetic data appears once, where a known answer is the point (the refinement recovers a
target it was made with); that test says so in its name.
"""

from __future__ import annotations

import json

import numpy as np
import pytest

pytest.importorskip("PySide6")
pytest.importorskip("pytestqt")

from PySide6 import QtCore, QtWidgets  # noqa: E402

from core import metrics  # noqa: E402
from core.session import Session  # noqa: E402
from tests.gui_support import (  # noqa: E402
    demo_preset,
    hprc_recording,
    hprc_session,
    make_window,
    mocha_recording,
    mouse_drag,
    recording_cell,
    synthetic_on_hprc,
    view_to_widget,
)
from tests.paths import HPRC  # noqa: E402

pytestmark = pytest.mark.usefixtures("isolated_settings")

#: the phonemes whose LO targets the refinement tests free (the same set in every test, so
#: the refinement is compiled once for all of them)
REFINE_FREE = ("AH", "ER", "UW", "S", "IH")


def _model_curve(win, channel="LO"):
    return np.array(win.plots.plots[channel].model.yData, copy=True)


def _single_segment(win, phoneme):
    cp = win.plots.plots["LO"]
    idx = [k for k, ph in enumerate(cp.curves.phonemes) if ph == phoneme]
    assert len(idx) == 1
    return idx[0]


def _points(item):
    """How many points a curve item draws (pyqtgraph keeps None for an emptied curve)."""
    return 0 if item.yData is None else len(item.yData)


def _segment(win, phoneme):
    """The (first) segment of ``phoneme`` in the current recording."""
    doc = win.doc
    return next(s for s in doc.recording.phones if doc.preset.label_map(s.label) == phoneme)


def _error_table(win):
    t = win.error_table
    return {t.item(r, 0).text(): tuple(t.item(r, c).text() for c in (1, 2, 3))
            for r in range(t.rowCount())}


def _expected_errors(doc):
    return {ch: (f"{e.rmse_mm:.2f}", f"{e.mae_mm:.2f}", str(e.n))
            for ch, e in metrics.recording_errors(doc.preset, doc.recording,
                                                  doc.channels()).items()}


def test_window_draws_every_channel_of_the_real_recording(qtbot):
    win = make_window(qtbot)
    doc = win.doc
    rec = doc.recording
    assert rec.path.name == HPRC.name
    assert list(win.plots.plots) == ["LO", "ULO", "LLO", "ULP", "LLP", "LW", "JO"]
    assert win.windowTitle() == "untitled session[*] \u2014 coartic"
    assert not win.isWindowModified()
    cp = win.plots.plots["LO"]
    assert cp.crosses.count == len(rec.phones) == 29
    assert cp.bands.labels[:5] == ["sp", "DH", "AH0", "B", "ER1"]
    # the recorded curve is the recording; the model is F + rest as core computes it
    np.testing.assert_array_equal(cp.observed.yData, rec.channels["LO"])
    np.testing.assert_allclose(cp.model.yData, metrics.predicted_channel(doc.preset, rec, "LO"),
                               atol=1e-9)
    assert cp.backdrop.rest == pytest.approx(rec.rest["LO"])
    # one dotted dominance per segment whose target moves the curve (T != 0), NaN-separated
    lm = doc.preset.label_map
    moving = sum(doc.value(lm(s.label), "LO", "T") != 0.0 for s in rec.phones)
    assert moving == 22
    assert np.isnan(cp.dominance.yData).sum() == moving
    # each cross sits on its target: T + rest at the segment's midpoint + dt
    k = _single_segment(win, "B")
    seg = rec.phones[k]
    pos = cp.crosses.pos(k)
    assert pos.x() == pytest.approx(0.5 * (seg.start + seg.end) + doc.value("B", "LO", "dt"))
    assert pos.y() == pytest.approx(rec.rest["LO"] + doc.value("B", "LO", "T"))
    # the x axes are linked
    assert cp.plot.getViewBox().linkedView(0) is None
    assert win.plots.plots["JO"].plot.getViewBox().linkedView(0) is cp.plot.getViewBox()
    # the error table is core's metrics for the document's preset, every channel
    assert _error_table(win) == _expected_errors(doc)
    assert win.refinement.history_label.text() == "History (no refinement yet)"


def test_help_lists_the_keyboard_shortcuts(qtbot):
    win = make_window(qtbot)
    box = win.show_shortcuts()
    assert box.isVisible()
    text = box.text()
    for key, what in (("Ctrl+R", "Refine"), ("Ctrl+Z", "Undo"), ("Ctrl+Return", "Accept"),
                      ("Ctrl+Space", "Play"), ("Ctrl+0", "Reset Zoom"), ("Ctrl+S", "Save")):
        assert f"<b>{key}</b>" in text and what in text
    assert "drag a target cross" in text
    box.accept()


def test_drag_target_moves_T_and_dt_and_the_curve_only_where_ER_dominates(qtbot):
    win = make_window(qtbot)
    doc = win.doc
    k = _single_segment(win, "ER")
    cp = win.plots.plots["LO"]
    seg = doc.recording.phones[k]
    assert seg.label == "ER1"
    mid = 0.5 * (seg.start + seg.end)
    rest = cp.curves.rest
    T0, dt0 = doc.value("ER", "LO", "T"), doc.value("ER", "LO", "dt")
    assert (T0, dt0) == (1.0, 0.0)  # the demo preset's rule of thumb
    before = _model_curve(win)
    start = view_to_widget(win.plots, cp.plot, mid, rest + T0)
    # 3 mm up and 15 ms later, in view coordinates
    end = view_to_widget(win.plots, cp.plot, mid + 0.015, rest + T0 + 3.0)
    live = []

    def between(step):
        live.append((doc.value("ER", "LO", "T"), win.doc.undo_stack.count()))

    mouse_drag(win.plots.viewport(), start, end, steps=6, between=between)
    T, dt = doc.value("ER", "LO", "T"), doc.value("ER", "LO", "dt")
    # where the mouse went, to the pixel: the target moved by as much
    vb = cp.plot.getViewBox()
    p0 = vb.mapSceneToView(win.plots.mapToScene(start.toPoint()))
    p1 = vb.mapSceneToView(win.plots.mapToScene(end.toPoint()))
    px = vb.viewPixelSize()
    assert T - T0 == pytest.approx(p1.y() - p0.y(), abs=1.5 * px[1])
    assert dt == pytest.approx(p1.x() - p0.x(), abs=1.5 * px[0])
    assert T == pytest.approx(4.0, abs=0.5) and dt == pytest.approx(0.015, abs=0.005)
    # the curves followed while dragging, without undo steps until the release
    # (the drag starts once the mouse has gone a few pixels: after a step or three)
    assert any(t != T0 for t, _ in live[:-1]) and all(n == 0 for _, n in live)
    assert doc.undo_stack.count() == 1
    assert (doc.phoneme, doc.channel) == ("ER", "LO")
    after = _model_curve(win)
    np.testing.assert_allclose(after, metrics.predicted_channel(doc.preset, doc.recording, "LO"),
                               atol=1e-9)
    # the curve rose around ER's target ...
    times = doc.recording.times
    i = int(np.argmin(np.abs(times - (mid + dt))))
    assert after[i] > before[i] + 1.0
    # ... and not beyond the bilabials that block coarticulation (k_R = 1): B before ER,
    # M after it
    assert doc.value("B", "LO", "k_R") == doc.value("M", "LO", "k_R") == 1.0
    far = (times < _segment(win, "B").start) | (times > _segment(win, "M").end)
    assert np.abs(after - before)[far].max() < 1e-3
    # the cross sits on the new target
    pos = cp.crosses.pos(k)
    assert pos.x() == pytest.approx(mid + dt) and pos.y() == pytest.approx(rest + T)
    assert win.isWindowModified()
    # one undo step restores both, exactly
    doc.undo_stack.undo()
    assert (doc.value("ER", "LO", "T"), doc.value("ER", "LO", "dt")) == (T0, dt0)
    np.testing.assert_array_equal(_model_curve(win), before)
    assert not win.isWindowModified()


def test_drag_target_stays_inside_its_segment(qtbot):
    win = make_window(qtbot)
    doc = win.doc
    k = _single_segment(win, "ER")
    cp = win.plots.plots["LO"]
    seg = doc.recording.phones[k]
    mid = 0.5 * (seg.start + seg.end)
    y = cp.curves.rest + doc.value("ER", "LO", "T")
    start = view_to_widget(win.plots, cp.plot, mid, y)
    end = view_to_widget(win.plots, cp.plot, seg.end + 0.3, y)
    mouse_drag(win.plots.viewport(), start, end)
    assert doc.value("ER", "LO", "dt") == pytest.approx(seg.end - mid)
    assert cp.crosses.pos(k).x() == pytest.approx(seg.end)


def test_slider_drag_is_one_undo_step_and_redraws_where_AH_acts(qtbot):
    from gui.param_panel import to_slider

    win = make_window(qtbot)
    doc = win.doc
    doc.select("AH", "LO")
    row = win.panel.rows["q_fw"]
    slider = row.slider
    before_curve = _model_curve(win)
    before_ulp = _model_curve(win, "ULP")
    before = doc.value("AH", "LO", "q_fw")
    assert before == 15.0
    assert row.info.text() == "t\u00bd 46 ms"  # ln 2 / 15 s
    # a real drag on the handle
    opt = QtWidgets.QStyleOptionSlider()
    slider.initStyleOption(opt)
    handle = slider.style().subControlRect(QtWidgets.QStyle.ComplexControl.CC_Slider, opt,
                                           QtWidgets.QStyle.SubControl.SC_SliderHandle, slider)
    start = QtCore.QPointF(handle.center())
    end = start + QtCore.QPointF(120, 0)
    mouse_drag(slider, start, end, steps=10)
    after = doc.value("AH", "LO", "q_fw")
    assert after > before * 1.5
    assert doc.undo_stack.count() == 1
    assert row.spin.value() == pytest.approx(after, rel=1e-2)
    assert row.info.text() == f"t\u00bd {np.log(2) / after * 1000:.0f} ms"
    curve = _model_curve(win)
    np.testing.assert_allclose(curve, metrics.predicted_channel(doc.preset, doc.recording, "LO"),
                               atol=1e-9)
    # a faster release changes LO after AH's targets, not past the M that blocks the last AH
    times = doc.recording.times
    diff = np.abs(curve - before_curve)
    assert diff.max() > 0.3
    assert diff[times > _segment(win, "M").end].max() < 1e-3
    # ULP is another channel: neither its parameters nor its curve changed
    assert doc.value("AH", "ULP", "q_fw") == before
    np.testing.assert_array_equal(_model_curve(win, "ULP"), before_ulp)
    doc.undo_stack.undo()
    assert doc.value("AH", "LO", "q_fw") == before
    np.testing.assert_array_equal(_model_curve(win), before_curve)
    assert slider.value() == to_slider("q_fw", before, row.span)
    doc.undo_stack.redo()
    assert doc.value("AH", "LO", "q_fw") == after


def test_spin_box_sets_exact_value_and_the_error_table_follows(qtbot):
    win = make_window(qtbot)
    doc = win.doc
    doc.select("UW", "LO")
    errors0 = _error_table(win)
    spin = win.panel.rows["T"].spin
    spin.selectAll()
    qtbot.keyClicks(spin, "-4.5")
    qtbot.keyClick(spin, QtCore.Qt.Key.Key_Return)
    assert doc.value("UW", "LO", "T") == -4.5
    assert doc.undo_stack.count() == 1
    errors1 = _error_table(win)
    assert errors1 == _expected_errors(doc)
    assert errors1["LO"] != errors0["LO"]
    assert {ch: v for ch, v in errors1.items() if ch != "LO"} == \
        {ch: v for ch, v in errors0.items() if ch != "LO"}
    assert win.isWindowModified() and win.windowTitle().count("[*]") == 1
    doc.undo_stack.undo()
    assert _error_table(win) == errors0


def test_bounds_table_shows_the_session_and_edits_are_undoable(qtbot):
    win = make_window(qtbot)
    doc = win.doc
    doc.select("AH", "LO")
    rows = win.panel.rows
    # the HPRC session's bounds, in the panel's units (dt in ms)
    b = doc.bound("AH", "LO", "q_bw")
    assert (b.lower, b.upper, b.free) == (1.0, 500.0, True)
    assert rows["q_bw"].free.isChecked()
    assert (rows["q_bw"].lower.value(), rows["q_bw"].upper.value()) == (1.0, 500.0)
    assert (rows["dt"].lower.value(), rows["dt"].upper.value()) == (-500.0, 500.0)
    # a is fixed: its bounds cannot be edited until it is freed
    row = rows["a"]
    assert not doc.bound("AH", "LO", "a").free
    assert not row.free.isChecked() and not row.upper.isEnabled()
    row.free.click()
    assert doc.bound("AH", "LO", "a").free and row.upper.isEnabled()
    row.upper.setValue(0.8)
    assert doc.bound("AH", "LO", "a").upper == pytest.approx(0.8)
    assert not doc.bound("AH", "ULP", "a").free  # another channel is untouched
    assert doc.undo_stack.count() == 2
    doc.undo_stack.undo()
    doc.undo_stack.undo()
    assert not doc.bound("AH", "LO", "a").free
    assert not row.free.isChecked()
    assert row.upper.value() == pytest.approx(1.0)


def test_variant_change_redraws_and_undoes(qtbot):
    win = make_window(qtbot)
    doc = win.doc
    before = _model_curve(win)
    win.panel.variant.setCurrentText("printed")
    assert doc.preset.variant == "printed"
    curve = _model_curve(win)
    # the demo preset mixes k_R = 0 and 1, so the two extent rules differ
    assert np.abs(curve - before).max() > 0.5
    np.testing.assert_allclose(curve, metrics.predicted_channel(doc.preset, doc.recording, "LO"),
                               atol=1e-9)
    doc.undo_stack.undo()
    assert doc.preset.variant == "monotone"
    np.testing.assert_array_equal(_model_curve(win), before)


# -- refinement ------------------------------------------------------------------------------
def _free_lo_targets(session, phonemes=REFINE_FREE):
    """Only LO's targets of ``phonemes`` free: a small problem, the same in every test."""
    from core.params import PARAM_SPECS
    from core.session import ParamBound

    session.set_free(list(PARAM_SPECS), False, channels=["LO"])
    for ph in phonemes:
        b = session.bound(ph, "LO", "T")
        session.set_bound(ph, "LO", "T", ParamBound(b.lower, b.upper, True, b.trust))


def _refine_options(**kw):
    from core.refine import RefineOptions

    # every phoneme its own values, however few its tokens in the one sentence
    return RefineOptions(channels=["LO"], **{"max_iter": 15, "max_time_s": 60,
                                             "min_tokens": 1, **kw})


def _run_refinement(qtbot, win):
    qtbot.mouseClick(win.refinement.refine_btn, QtCore.Qt.MouseButton.LeftButton)
    assert win.refinement.worker is not None and win.refinement.cancel_btn.isEnabled()
    assert not win.refinement.refine_btn.isEnabled()
    qtbot.waitUntil(lambda: win.refinement.worker is None, timeout=120_000)
    res = win.doc.proposal
    assert res is not None, win.refinement.refine_status.text()
    assert res.ok, res.message
    return res


def test_refine_on_the_real_recording_lowers_the_LO_error_accept_and_undo(qtbot):
    win = make_window(qtbot)
    doc = win.doc
    rec = doc.recording
    _free_lo_targets(doc.session)
    win.refinement.refine_options = _refine_options
    seed = doc.preset.copy()
    errors0 = _error_table(win)
    res = _run_refinement(qtbot, win)
    assert sorted(k[0] for k in res.free) == sorted(REFINE_FREE)
    seed_lo = metrics.recording_errors(seed, rec, ["LO"])["LO"]
    prop_lo = metrics.recording_errors(res.proposal, rec, ["LO"])["LO"]
    assert prop_lo.rmse_mm < seed_lo.rmse_mm - 0.1
    # the before/after table is the result's numbers, which are core's metrics
    assert win.refinement.proposal_table.rowCount() == 1
    cells = [win.refinement.proposal_table.item(0, c).text() for c in range(5)]
    assert cells == ["LO", HPRC.name, f"{seed_lo.rmse_mm:.2f}", f"{prop_lo.rmse_mm:.2f}",
                     f"{prop_lo.mae_mm:.2f}"]
    # the proposal is drawn (dashed), nothing applied yet
    np.testing.assert_allclose(win.plots.plots["LO"].proposal.yData,
                               metrics.predicted_channel(res.proposal, rec, "LO"), atol=1e-9)
    assert doc.preset.to_json() == seed.to_json()
    assert win.refinement.accept_btn.isEnabled() and win.refinement.reject_btn.isEnabled()
    assert "Accept or Reject" in win.refinement.refine_status.text()
    qtbot.mouseClick(win.refinement.accept_btn, QtCore.Qt.MouseButton.LeftButton)
    assert doc.preset.to_json() == res.proposal.to_json()
    assert doc.proposal is None and _points(win.plots.plots["LO"].proposal) == 0
    assert not win.refinement.accept_btn.isEnabled()
    assert _error_table(win) == _expected_errors(doc)
    assert _error_table(win)["LO"][0] == f"{prop_lo.rmse_mm:.2f}"
    assert len(doc.history()) == 1 and doc.history()[0].accepted is True
    assert (win.refinement.history.count() == 1
            and win.refinement.history_label.text() == "History (1)")
    text = win.refinement.history.item(0).text()
    assert text.startswith("\u2713 accepted")
    assert "accepted" in text and f"LO {seed_lo.rmse_mm:.2f}\u2192{prop_lo.rmse_mm:.2f}" in text
    assert doc.undo_stack.count() == 1 and win.isWindowModified()
    doc.undo_stack.undo()
    assert doc.preset.to_json() == seed.to_json()
    assert doc.history() == [] and win.refinement.history.count() == 0
    assert "undone" in win.refinement.refine_status.text()
    assert _error_table(win) == errors0


def test_refine_recovers_a_known_target_on_synthetic_data_accept_and_undo(qtbot):
    # a recording made by the model with known targets on the HPRC segmentation: only here
    # is the right answer known
    truth = demo_preset()
    truth.set("AH", "LO", "T", 6.0)  # the demo seed says 3
    truth.set("IH", "LO", "T", 4.0)  # and 2
    synth = synthetic_on_hprc(truth, noise_mm=0.1)
    win = make_window(qtbot, recordings=[synth])
    doc = win.doc
    assert doc.preset.get("AH", "LO", "T") == 3.0
    _free_lo_targets(doc.session)
    win.refinement.refine_options = _refine_options
    seed = doc.preset.copy()
    res = _run_refinement(qtbot, win)
    assert res.proposal.get("AH", "LO", "T") == pytest.approx(6.0, abs=0.3)
    assert res.proposal.get("IH", "LO", "T") == pytest.approx(4.0, abs=0.3)
    assert res.proposal.get("ER", "LO", "T") == pytest.approx(1.0, abs=0.3)  # unchanged truth
    assert doc.preset.get("AH", "LO", "T") == 3.0  # nothing applied yet
    qtbot.mouseClick(win.refinement.accept_btn, QtCore.Qt.MouseButton.LeftButton)
    assert doc.preset.get("AH", "LO", "T") == res.proposal.get("AH", "LO", "T")
    assert len(doc.history()) == 1 and doc.history()[0].accepted is True
    assert win.refinement.history.count() == 1
    assert doc.undo_stack.count() == 1
    doc.undo_stack.undo()
    assert doc.preset.to_json() == seed.to_json()
    assert doc.history() == []


def test_refine_cancel_keeps_the_window_alive(qtbot):
    win = make_window(qtbot)
    _free_lo_targets(win.doc.session)
    win.refinement.refine_options = lambda: _refine_options(max_iter=200)
    seed = win.doc.preset.to_json()
    win.refinement.start()
    win.refinement.cancel()
    qtbot.waitUntil(lambda: win.refinement.worker is None, timeout=120_000)
    assert win.refinement.refine_btn.isEnabled() and not win.refinement.cancel_btn.isEnabled()
    res = win.doc.proposal
    if res is not None:
        assert res.status in ("cancelled", "converged", "max_iter")
    win.refinement.reject()
    assert win.doc.proposal is None
    assert win.doc.preset.to_json() == seed


# -- files -----------------------------------------------------------------------------------
def _bad_files(tmp_path):
    truncated = tmp_path / "truncated.mat"
    truncated.write_bytes(HPRC.read_bytes()[:3000])  # the real file, cut short
    empty = tmp_path / "empty.json"
    empty.write_bytes(b"")
    no_time = tmp_path / "no_time.csv"
    no_time.write_text("LO_mm,ULP_mm\n25.1,9.7\n25.3,9.8\n")
    broken = tmp_path / "broken.json"
    broken.write_text('{"format": "coartic-session", "schema_version": 1, "preset": [}')
    return {"truncated.mat": truncated, "empty.json": empty, "no_time.csv": no_time,
            "broken.json": broken}


@pytest.mark.parametrize(("action", "name", "problem"), [
    ("open", "broken.json", "not valid JSON"),
    ("open", "empty.json", "not valid JSON"),
    ("open_recordings", "truncated.mat", "cannot read the MAT file"),
    ("open_recordings", "empty.json", "empty file"),
    ("open_recordings", "no_time.csv", "no time column"),
])
def test_bad_file_from_the_file_menu_gives_a_dialog_and_keeps_the_session(
        qtbot, tmp_path, monkeypatch, action, name, problem):
    win = make_window(qtbot)
    doc = win.doc
    doc.select("AH", "LO")
    win.panel.rows["T"].spin.setValue(4.0)
    preset = doc.preset.to_json()
    refs = list(doc.session.recordings)
    curve = _model_curve(win)
    bad = _bad_files(tmp_path)[name]
    monkeypatch.setattr(QtWidgets.QFileDialog, "getOpenFileName",
                        lambda *a, **k: (str(bad), ""))
    monkeypatch.setattr(QtWidgets.QFileDialog, "getOpenFileNames",
                        lambda *a, **k: ([str(bad)], ""))
    win.action_set[action].trigger()
    box = win.messages.last
    assert box is not None and box.isVisible()
    assert box.icon() == QtWidgets.QMessageBox.Icon.Warning
    assert box.text() == box.windowTitle()  # the headline, also where titles are not shown
    assert name in box.informativeText() and problem in box.informativeText()
    assert win.doc is doc and doc.preset.to_json() == preset
    assert doc.recordings == [hprc_recording()] and doc.session.recordings == refs
    assert doc.undo_stack.count() == 1 and win.isWindowModified()
    np.testing.assert_array_equal(_model_curve(win), curve)
    box.accept()


def test_save_reopen_compare(qtbot, tmp_path, monkeypatch):
    win = make_window(qtbot)
    doc = win.doc
    doc.select("AH", "LO")
    win.panel.rows["T"].spin.setValue(5.5)
    win.panel.rows["a"].free.click()
    path = tmp_path / "tuned.json"
    monkeypatch.setattr(QtWidgets.QFileDialog, "getSaveFileName",
                        lambda *a, **k: (str(path), ""))
    win.action_set["save"].trigger()  # no file yet: Save asks where (Save As)
    assert path.exists() and not win.isWindowModified()
    assert win.doc.path == path
    assert win.windowTitle() == "tuned.json[*] \u2014 coartic"
    saved = json.loads(path.read_text())
    assert saved["format"] == "coartic-session"
    assert win.files.recent_files()[0] == str(path.resolve())
    win2 = make_window(qtbot, recordings=[])
    assert win2.open_session(path)
    d2 = win2.doc
    assert d2.preset.to_json() == doc.preset.to_json()
    assert d2.bound("AH", "LO", "a").free
    assert not win2.isWindowModified()
    # the recording came back from its reference in the file: the same real data and curves
    assert len(d2.recordings) == 1 and not d2.problems
    np.testing.assert_array_equal(d2.recording.channels["LO"], doc.recording.channels["LO"])
    np.testing.assert_allclose(_model_curve(win2), _model_curve(win), atol=1e-12)


def test_autosave_and_recovery(qtbot, tmp_path, monkeypatch):
    win = make_window(qtbot)
    doc = win.doc
    path = tmp_path / "s.json"
    win.files.save_to(path)
    doc.select("AH", "LO")
    win.panel.rows["T"].spin.setValue(2.5)
    auto = win.files.autosave()
    assert auto == tmp_path / "s.autosave.json" and auto.exists()
    # as if the program had stopped here: a new window opens the session and recovers
    monkeypatch.setattr(QtWidgets.QMessageBox, "question",
                        lambda *a, **k: QtWidgets.QMessageBox.StandardButton.Yes)
    import os
    import time

    t = time.time()
    os.utime(path, (t - 60, t - 60))
    win2 = make_window(qtbot, recordings=[])
    assert win2.open_session(path)
    assert win2.doc.value("AH", "LO", "T") == 2.5
    assert win2.doc.path == path and win2.isWindowModified()
    assert win2.doc.recordings and win2.doc.recording.path.name == HPRC.name


def test_import_export_preset_and_export_plot(qtbot, tmp_path):
    win = make_window(qtbot)
    doc = win.doc
    doc.select("AH", "LO")
    win.panel.rows["T"].spin.setValue(3.5)
    out = tmp_path / "p.json"
    assert win.files.export_preset(out)
    assert json.loads(out.read_text())["phonemes"]["AH"]["LO"]["T"] == 3.5
    win.panel.rows["T"].spin.setValue(-1.0)
    curve = _model_curve(win)
    assert win.files.import_preset(out)
    assert doc.value("AH", "LO", "T") == 3.5
    assert win.panel.rows["T"].spin.value() == 3.5
    assert not np.array_equal(_model_curve(win), curve)
    doc.undo_stack.undo()
    assert doc.value("AH", "LO", "T") == -1.0
    np.testing.assert_array_equal(_model_curve(win), curve)
    assert win.files.export_plot(tmp_path / "plot.png") and (tmp_path / "plot.png").stat().st_size
    assert win.files.export_plot(tmp_path / "plot.svg")
    assert "<svg" in (tmp_path / "plot.svg").read_text()[:2000]
    # the preset carries what `coartic export` writes of where it came from
    prov = json.loads(out.read_text())["provenance"]
    assert {"exported", "exported_from", "refinements_accepted"} <= set(prov)
    # into a folder that does not exist: a message naming it, nothing written, no crash
    for export, name in ((win.files.export_preset, "p.json"), (win.files.export_plot, "f.svg")):
        missing = tmp_path / "no_such_folder" / name
        assert not export(missing)
        text = win.files.messages.last.informativeText()
        assert "no_such_folder" in text and "does not exist" in text and "Errno" not in text
        assert not missing.parent.exists()


def test_overlay_of_two_real_recordings_aligned_at_a_shared_phone(qtbot):
    from core.recording import file_checksum
    from core.session import RecordingRef

    hprc, mocha = hprc_recording(), mocha_recording()
    session = hprc_session()
    session.recordings.append(RecordingRef(mocha.path.as_posix(), file_checksum(mocha.path),
                                           mocha.format))
    win = make_window(qtbot, recordings=[hprc, mocha], session=session)
    doc = win.doc
    win.recordings.proxy.setData(win.recordings.proxy.index(1, 0),
                                 QtCore.Qt.CheckState.Checked,
                                 QtCore.Qt.ItemDataRole.CheckStateRole)
    assert doc.shown_recordings() == [0, 1]
    cp = win.plots.plots["LO"]
    d, m = cp.overlay_items[0]
    np.testing.assert_array_equal(d.xData, mocha.times)  # not aligned yet
    np.testing.assert_array_equal(d.yData, mocha.channels["LO"])
    assert "(+1 overlaid)" in win.plots.acoustic.wave_plot.titleLabel.text  # the top pane
    # HPRC's "S" (the /s/ of "slid", 0.958 s) and MOCHA's "s" (0.50 s) are one phoneme
    k = next(i for i, s in enumerate(hprc.phones) if s.label == "S")
    m_s = next(s for s in mocha.phones if s.label == "s")
    win.recordings.align.setCurrentIndex(win.recordings.align.findData(k))
    assert "S" in win.recordings.align.currentText()
    shift = hprc.phones[k].start - m_s.start
    assert shift == pytest.approx(0.458, abs=1e-3)
    cp = win.plots.plots["LO"]  # the plots are rebuilt for a new alignment
    d, m = cp.overlay_items[0]
    np.testing.assert_allclose(d.xData, mocha.times + shift)
    np.testing.assert_allclose(m.xData, mocha.times + shift)
    # and at "IH1" of "slid" and MOCHA's "i" of "this"
    k = next(i for i, s in enumerate(hprc.phones) if s.label == "IH1")
    m_i = next(s for s in mocha.phones if s.label == "i")
    win.recordings.align.setCurrentIndex(win.recordings.align.findData(k))
    np.testing.assert_allclose(win.plots.plots["LO"].overlay_items[0][0].xData,
                               mocha.times + hprc.phones[k].start - m_i.start)
    # MOCHA has no lip-width sensor: nothing overlaid on LW
    assert _points(win.plots.plots["LW"].overlay_items[0][0]) == 0


def test_the_audio_menu_says_in_words_why_the_sound_cannot_play(qtbot):
    win = make_window(qtbot)
    assert win.doc.recording.audio is not None  # HPRC has its audio
    ok, why = win.player.can_play(win.doc.recording)
    if ok:
        pytest.skip("this machine can play audio")
    status = win.action_set["audio_status"]
    assert why and not status.isEnabled()
    assert status.text().startswith(f"Sound unavailable: {why}")
    assert status in win.menus["&Audio"].actions()
    # the cursor still plays, silently, on its own clock
    assert win.action_set["play"].isEnabled()


# -- the bundled demo session: four real recordings ------------------------------------------
def _demo():
    from gui.app import demo_session

    path = demo_session()
    if not path.exists():
        pytest.skip("no demo session")
    return path


def test_demo_session_save_reopen_compare(qtbot, tmp_path):
    import shutil

    demo = _demo()
    # a copy beside the original, so the recordings' relative paths still resolve
    copy = demo.with_name(f"test-gui-{tmp_path.name}.json")
    shutil.copy(demo, copy)
    try:
        win = make_window(qtbot, recordings=[])
        assert win.open_session(copy)
        doc = win.doc
        assert doc.recordings and not doc.problems
        assert "LO" in win.plots.plots and len(win.plots.plots) >= 3
        assert win.windowTitle() == f"{copy.name}[*] \u2014 coartic"
        ph = doc.phoneme
        old_T = doc.value(ph, "LO", "T")
        doc.select(ph, "LO")
        win.panel.rows["T"].spin.setValue(old_T + 1.5)
        win.panel.rows["k_R"].free.click()
        assert win.isWindowModified()
        out = tmp_path / "saved.json"
        assert win.files.save_to(out)
        assert not win.isWindowModified()
        win2 = make_window(qtbot, recordings=[])
        assert win2.open_session(out)
        d2 = win2.doc
        assert d2.preset.to_json() == doc.preset.to_json()
        assert d2.bound(ph, "LO", "k_R") == doc.bound(ph, "LO", "k_R")
        assert len(d2.recordings) == len(doc.recordings)
        np.testing.assert_allclose(_model_curve(win2), _model_curve(win))
    finally:
        copy.unlink(missing_ok=True)


def test_drop_recording_files_on_the_window(qtbot):
    from PySide6 import QtGui

    mocha = mocha_recording()
    win = make_window(qtbot, recordings=[])
    mime = QtCore.QMimeData()
    mime.setUrls([QtCore.QUrl.fromLocalFile(str(mocha.path))])
    pos = QtCore.QPointF(win.rect().center())
    ev = QtGui.QDropEvent(pos, QtCore.Qt.DropAction.CopyAction, mime,
                          QtCore.Qt.MouseButton.LeftButton, QtCore.Qt.KeyboardModifier.NoModifier)
    win.dropEvent(ev)
    assert len(win.doc.recordings) == 1
    assert (win.recordings.proxy.rowCount() == 1
            and recording_cell(win.recordings, 0, "name") == "fsew0_001.ema")
    assert list(win.plots.plots) == list(mocha.channels)
    np.testing.assert_array_equal(win.plots.plots["LO"].observed.yData, mocha.channels["LO"])
    win.doc.undo_stack.undo()
    assert win.doc.recordings == [] and win.doc.session.recordings == []


def test_screenshot_command(tmp_path):
    import argparse

    _demo()
    from gui import app

    out = tmp_path / "shot.png"
    assert app.main(argparse.Namespace(paths=[], screenshot=str(out))) == 0
    assert out.stat().st_size > 10_000


@pytest.mark.parametrize(("phoneme", "name", "box", "typed", "words"), [
    ("B", "T", "lower", "50", "is above upper"),  # the crash: above the upper bound
    ("AH", "k_R", "upper", "5", "k_R = 5.0 is out of range"),  # k_R lies in [0, 1]
    ("AH", "q_bw", "lower", "0", "q_bw = 0.0 is out of range"),  # a rate above 0
])
def test_a_bound_the_session_would_refuse_is_refused_where_it_is_typed(
        qtbot, tmp_path, phoneme, name, box, typed, words):
    win = make_window(qtbot)
    doc = win.doc
    doc.select(phoneme, "LO")
    row = win.panel.rows[name]
    if not row.free.isChecked():
        row.free.click()
    if name == "T":  # a value above the upper bound first, as the user did
        row.spin.setFocus()
        row.spin.selectAll()
        qtbot.keyClicks(row.spin, "30")
        qtbot.keyClick(row.spin, QtCore.Qt.Key.Key_Return)
    before, steps = doc.bound(phoneme, "LO", name), doc.undo_stack.count()
    spin = getattr(row, box)
    spin.setFocus()
    spin.selectAll()
    qtbot.keyClicks(spin, typed)
    qtbot.keyClick(spin, QtCore.Qt.Key.Key_Return)
    # nothing changed, no undo step, the box shows the bound as it is, the status line why
    assert doc.bound(phoneme, "LO", name) == before and doc.undo_stack.count() == steps
    assert spin.value() == pytest.approx(getattr(before, box) * row.scale)
    assert words in win.status.currentMessage()
    # and what is saved opens again
    path = tmp_path / "s.json"
    doc.session.save(path)
    Session.load(path)


def test_the_window_fits_a_laptops_screen_and_its_plots_titles_fit_them(qtbot):
    win = make_window(qtbot)
    hint = win.minimumSizeHint()
    assert hint.width() <= 1280 and hint.height() <= 720, hint  # a 1366 x 768 screen
    win.resize(1366, 768)
    for _ in range(5):
        QtWidgets.QApplication.processEvents()
    assert win.width() == 1366 and win.height() == 768
    for cp in win.plots.plots.values():
        axis = cp.plot.getAxis("left")
        title = axis.label.toPlainText().strip()
        assert title in (f"{cp.channel} (mm)", cp.channel)
        # the rotated title is no longer than its plot is high
        assert axis.label.boundingRect().width() <= cp.plot.getViewBox().height() + 8, title
    win.resize(1600, 1200)  # taller plots: the unit comes back
    for _ in range(5):
        QtWidgets.QApplication.processEvents()
    assert all(cp.plot.getAxis("left").label.toPlainText().strip().endswith("(mm)")
               for cp in win.plots.plots.values())
