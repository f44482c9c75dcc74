"""The tuning GUI, driven through its real widgets (offscreen): targets, sliders, undo,
refinement, files and error dialogs."""

from __future__ import annotations

import json
import sys
from pathlib import Path

import numpy as np
import pytest

pytest.importorskip("PySide6")
pytest.importorskip("pytestqt")
sys.path.insert(0, str(Path(__file__).parent))

from conftest_gui import (  # noqa: E402
    isolated_settings,  # noqa: F401 (fixture)
    make_window,
    mouse_drag,
    synth_recording,
    view_to_widget,
)
from PySide6 import QtCore, QtWidgets  # noqa: E402

pytestmark = pytest.mark.usefixtures("isolated_settings")


def _model_curve(win, channel="LO"):
    return np.array(win.plots.plots[channel].model.yData, copy=True)


def _single_segment(win, phoneme):
    cp = win.plots.plots["LO"]
    idx = [k for k, ph in enumerate(cp.curves.phonemes) if ph == phoneme]
    assert len(idx) == 1
    return idx[0]


def test_window_draws_every_channel_with_targets_and_bands(qtbot):
    win = make_window(qtbot)
    assert set(win.plots.plots) == {"LO", "ULP"}
    cp = win.plots.plots["LO"]
    rec = win.doc.recording
    assert len(cp.targets) == len(rec.phones)
    assert len(cp.bands.labels) == len(rec.phones)
    assert np.all(np.isfinite(cp.model.yData))
    # all dominances of a plot are one item with NaN separators (shown where T != 0)
    win.doc.preset.set("AH", "LO", "T", 5.0)
    win.doc.preset.set("B", "LO", "T", -5.0)
    win.doc.changed.emit("", "LO")
    assert np.isnan(cp.dominance.yData).sum() == 3  # AH twice, B once
    # the x axes are linked
    assert cp.plot.getViewBox().linkedView(0) is None
    assert win.plots.plots["ULP"].plot.getViewBox().linkedView(0) is cp.plot.getViewBox()
    assert win.error_table.rowCount() == 2


def test_drag_target_moves_T_and_dt_and_the_curve(qtbot):
    win = make_window(qtbot)
    doc = win.doc
    k = _single_segment(win, "ER")
    cp = win.plots.plots["LO"]
    seg = doc.recording.phones[k]
    mid = 0.5 * (seg.start + seg.end)
    rest = cp.curves.rest
    assert doc.value("ER", "LO", "T") == 0.0
    before = _model_curve(win)
    start = view_to_widget(win.plots, cp.plot, mid, rest)
    # 3 mm up and 15 ms later, in view coordinates
    end = view_to_widget(win.plots, cp.plot, mid + 0.015, rest + 3.0)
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
    assert T == pytest.approx(p1.y() - p0.y(), abs=1.5 * px[1])
    assert dt == pytest.approx(p1.x() - p0.x(), abs=1.5 * px[0])
    assert T == pytest.approx(3.0, abs=0.5) and dt == pytest.approx(0.015, abs=0.005)
    # the curves followed while dragging, without undo steps until the release
    assert live[2][0] != 0.0 and all(n == 0 for _, n in live)
    assert doc.undo_stack.count() == 1
    assert (doc.phoneme, doc.channel) == ("ER", "LO")
    after = _model_curve(win)
    i = int(np.argmin(np.abs(doc.recording.times - (mid + dt))))
    assert after[i] > before[i] + 1.0
    # the cross sits on the new target
    pos = cp.targets[k].pos()
    assert pos.x() == pytest.approx(mid + dt) and pos.y() == pytest.approx(rest + T)
    # one undo step restores both
    doc.undo_stack.undo()
    assert doc.value("ER", "LO", "T") == 0.0 and doc.value("ER", "LO", "dt") == 0.0
    np.testing.assert_allclose(_model_curve(win), before)


def test_drag_target_stays_inside_its_segment(qtbot):
    win = make_window(qtbot)
    doc = win.doc
    k = _single_segment(win, "ER")
    cp = win.plots.plots["LO"]
    seg = doc.recording.phones[k]
    mid = 0.5 * (seg.start + seg.end)
    start = view_to_widget(win.plots, cp.plot, mid, cp.curves.rest)
    end = view_to_widget(win.plots, cp.plot, seg.end + 0.3, cp.curves.rest)
    mouse_drag(win.plots.viewport(), start, end)
    assert doc.value("ER", "LO", "dt") == pytest.approx(seg.end - mid)


def test_slider_drag_is_one_undo_step_and_redraws(qtbot):
    win = make_window(qtbot)
    doc = win.doc
    doc.preset.set("AH", "LO", "T", 6.0)
    doc.changed.emit("", "")
    doc.select("AH", "LO")
    row = win.panel.rows["q_fw"]
    slider = row.slider
    before_curve = _model_curve(win)
    before = doc.value("AH", "LO", "q_fw")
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
    assert "ms" in row.info.text()
    curve = _model_curve(win)
    assert not np.allclose(curve, before_curve)
    # ULP is another channel: its parameters did not change
    assert doc.value("AH", "ULP", "q_fw") == before
    doc.undo_stack.undo()
    assert doc.value("AH", "LO", "q_fw") == before
    np.testing.assert_allclose(_model_curve(win), before_curve)
    assert slider.value() == pytest.approx(
        __import__("gui.param_panel", fromlist=["to_slider"]).to_slider("q_fw", before))
    doc.undo_stack.redo()
    assert doc.value("AH", "LO", "q_fw") == after


def test_spin_box_sets_exact_value_and_error_updates(qtbot):
    win = make_window(qtbot)
    doc = win.doc
    doc.select("AH", "LO")
    rmse0 = float(win.error_table.item(0, 1).text())
    spin = win.panel.rows["T"].spin
    spin.selectAll()
    qtbot.keyClicks(spin, "6")
    qtbot.keyClick(spin, QtCore.Qt.Key.Key_Return)
    assert doc.value("AH", "LO", "T") == 6.0
    assert doc.undo_stack.count() == 1
    rmse1 = float(win.error_table.item(0, 1).text())
    assert rmse1 < rmse0  # 6 mm is the true value for AH
    assert win.isWindowModified()
    assert "*" in win.windowTitle() or win.windowTitle().count("[*]") == 1


def test_free_flag_and_bounds_are_undoable(qtbot):
    win = make_window(qtbot)
    doc = win.doc
    doc.select("AH", "LO")
    row = win.panel.rows["a"]
    assert not doc.bound("AH", "LO", "a").free
    row.free.click()
    assert doc.bound("AH", "LO", "a").free
    row.upper.setValue(0.8)
    assert doc.bound("AH", "LO", "a").upper == pytest.approx(0.8)
    assert doc.undo_stack.count() == 2
    doc.undo_stack.undo()
    doc.undo_stack.undo()
    assert not doc.bound("AH", "LO", "a").free
    assert not row.free.isChecked()


def test_variant_change_redraws_and_undoes(qtbot):
    win = make_window(qtbot)
    doc = win.doc
    doc.preset.set("B", "LO", "k_R", 0.0)
    doc.preset.set("B", "LO", "T", -8.0)
    doc.preset.set("AH", "LO", "k_R", 0.5)
    doc.changed.emit("", "")
    before = _model_curve(win)
    win.panel.variant.setCurrentText("printed")
    assert doc.preset.variant == "printed"
    assert not np.allclose(_model_curve(win), before)
    doc.undo_stack.undo()
    assert doc.preset.variant == "monotone"
    np.testing.assert_allclose(_model_curve(win), before)


def test_refine_accept_and_undo(qtbot):
    from core.refine import RefineOptions
    from core.session import ParamBound

    win = make_window(qtbot)
    doc = win.doc
    # a small problem: LO only, the targets of two phonemes free, nothing else
    s = doc.session
    s.set_free(["q_bw", "q_fw", "c_bw", "c_fw"], False, channels=["LO", "ULP"])
    s.set_free(["T"], False, channels=["LO", "ULP"])
    for ph in ("AH", "B"):
        b = s.bound(ph, "LO", "T")
        s.set_bound(ph, "LO", "T", ParamBound(b.lower, b.upper, True, b.trust))
    win.refine_options = lambda: RefineOptions(channels=["LO"], max_iter=30, max_time_s=60)
    seed = doc.preset.copy()
    qtbot.mouseClick(win.refine_btn, QtCore.Qt.MouseButton.LeftButton)
    assert win.worker is not None and win.cancel_btn.isEnabled()
    qtbot.waitUntil(lambda: win.worker is None, timeout=180_000)
    res = doc.proposal
    assert res is not None, win.refine_status.text()
    assert res.ok
    assert res.proposal.get("AH", "LO", "T") == pytest.approx(6.0, abs=0.7)
    assert win.proposal_table.rowCount() == 1
    assert len(win.plots.plots["LO"].proposal.yData) > 0  # the proposal is drawn
    assert doc.preset.get("AH", "LO", "T") == 0.0  # nothing applied yet
    qtbot.mouseClick(win.accept_btn, QtCore.Qt.MouseButton.LeftButton)
    assert doc.preset.get("AH", "LO", "T") == res.proposal.get("AH", "LO", "T")
    assert len(doc.history()) == 1 and doc.history()[0].accepted is True
    assert win.history.count() == 1
    assert doc.proposal is None
    assert doc.undo_stack.count() == 1
    doc.undo_stack.undo()
    assert doc.preset.to_json() == seed.to_json()
    assert doc.history() == []


def test_refine_cancel_keeps_the_window_alive(qtbot):
    from core.refine import RefineOptions

    win = make_window(qtbot)
    win.refine_options = lambda: RefineOptions(channels=["LO"], max_iter=200)
    win.start_refinement()
    win.cancel_refinement()
    qtbot.waitUntil(lambda: win.worker is None, timeout=180_000)
    assert win.refine_btn.isEnabled()
    res = win.doc.proposal
    if res is not None:
        assert res.status in ("cancelled", "converged", "max_iter")
    win.reject_proposal()
    assert win.doc.proposal is None


def test_bad_session_from_menu_gives_dialog_and_keeps_session(qtbot, tmp_path, monkeypatch):
    win = make_window(qtbot)
    doc = win.doc
    doc.select("AH", "LO")
    win.panel.rows["T"].spin.setValue(4.0)
    preset = doc.preset.to_json()
    bad = tmp_path / "broken.json"
    bad.write_text('{"format": "coartic-session", "schema_version": 1, "preset": [}')
    monkeypatch.setattr(QtWidgets.QFileDialog, "getOpenFileName",
                        lambda *a, **k: (str(bad), ""))
    monkeypatch.setattr(QtWidgets.QMessageBox, "question",
                        lambda *a, **k: QtWidgets.QMessageBox.StandardButton.Discard)
    win.act_open.trigger()
    box = win.last_message
    assert box is not None and box.isVisible()
    assert "broken.json" in box.text()
    assert win.doc is doc and doc.preset.to_json() == preset
    assert doc.undo_stack.count() == 1
    box.accept()


def test_bad_recording_from_menu_gives_dialog(qtbot, tmp_path, monkeypatch):
    win = make_window(qtbot)
    n = len(win.doc.recordings)
    bad = tmp_path / "noise.mat"
    bad.write_bytes(b"not a matlab file")
    monkeypatch.setattr(QtWidgets.QFileDialog, "getOpenFileNames",
                        lambda *a, **k: ([str(bad)], ""))
    win.act_open_rec.trigger()
    assert win.last_message is not None and win.last_message.isVisible()
    assert "noise.mat" in win.last_message.text()
    assert len(win.doc.recordings) == n and win.doc.undo_stack.count() == 0


def test_save_reopen_compare(qtbot, tmp_path, monkeypatch):
    win = make_window(qtbot)
    doc = win.doc
    doc.select("AH", "LO")
    win.panel.rows["T"].spin.setValue(5.5)
    win.panel.rows["a"].free.click()
    path = tmp_path / "tuned.json"
    monkeypatch.setattr(QtWidgets.QFileDialog, "getSaveFileName",
                        lambda *a, **k: (str(path), ""))
    win.act_save.trigger()  # no file yet: Save asks where (Save As)
    assert path.exists() and not win.isWindowModified()
    assert win.doc.path == path
    saved = json.loads(path.read_text())
    assert saved["format"] == "coartic-session"
    assert win.recent_files()[0] == str(path.resolve())
    win2 = make_window(qtbot, recordings=[])
    assert win2.open_session(path)
    d2 = win2.doc
    assert d2.preset.to_json() == doc.preset.to_json()
    assert d2.bound("AH", "LO", "a").free
    assert not win2.isWindowModified()


def test_autosave_and_recovery(qtbot, tmp_path, monkeypatch):
    win = make_window(qtbot)
    doc = win.doc
    path = tmp_path / "s.json"
    win._save_to(path)
    doc.select("AH", "LO")
    win.panel.rows["T"].spin.setValue(2.5)
    auto = win.autosave()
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


def test_import_export_preset_and_export_plot(qtbot, tmp_path):
    win = make_window(qtbot)
    doc = win.doc
    doc.select("AH", "LO")
    win.panel.rows["T"].spin.setValue(3.0)
    out = tmp_path / "p.json"
    assert win.export_preset(out)
    win.panel.rows["T"].spin.setValue(-1.0)
    assert win.import_preset(out)
    assert doc.value("AH", "LO", "T") == 3.0
    doc.undo_stack.undo()
    assert doc.value("AH", "LO", "T") == -1.0
    assert win.export_plot(tmp_path / "plot.png") and (tmp_path / "plot.png").stat().st_size
    assert win.export_plot(tmp_path / "plot.svg")
    assert "<svg" in (tmp_path / "plot.svg").read_text()[:2000]


def test_overlay_aligned_at_a_phone(qtbot):
    a, b = synth_recording("a", seed=0), synth_recording("b", seed=3)
    win = make_window(qtbot, recordings=[a, b])
    item = win.rec_list.item(1)
    item.setCheckState(QtCore.Qt.CheckState.Checked)
    assert win.doc.shown_recordings() == [0, 1]
    k = 4  # ER1
    win.align.setCurrentIndex(win.align.findData(k))
    cp = win.plots.plots["LO"]
    d, _m = cp.overlay_items[0]
    shift = a.phones[k].start - b.phones[k].start
    assert d.xData[0] == pytest.approx(b.times[0] + shift)


def test_audio_is_disabled_with_a_reason_where_it_cannot_play(qtbot):
    win = make_window(qtbot)
    ok, why = win.player.can_play(win.doc.recording)
    if ok:
        pytest.skip("this machine can play audio")
    assert why and not win.act_play.isEnabled()
    assert f"unavailable: {why}" in win.act_play.toolTip()


# -- the bundled demo session: real recordings ----------------------------------------------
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
        ph = doc.phoneme
        old_T = doc.value(ph, "LO", "T")
        doc.select(ph, "LO")
        win.panel.rows["T"].spin.setValue(old_T + 1.5)
        win.panel.rows["k_R"].free.click()
        assert win.isWindowModified()
        out = tmp_path / "saved.json"
        assert win._save_to(out)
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

    demo = _demo()
    win = make_window(qtbot, recordings=[])
    mocha = demo.parent.parent / "data" / "mocha" / "fsew0_001.ema"
    if not mocha.exists():
        pytest.skip("no MOCHA recording")
    mime = QtCore.QMimeData()
    mime.setUrls([QtCore.QUrl.fromLocalFile(str(mocha))])
    pos = QtCore.QPointF(win.rect().center())
    ev = QtGui.QDropEvent(pos, QtCore.Qt.DropAction.CopyAction, mime,
                          QtCore.Qt.MouseButton.LeftButton, QtCore.Qt.KeyboardModifier.NoModifier)
    win.dropEvent(ev)
    assert len(win.doc.recordings) == 1
    assert win.rec_list.count() == 1 and win.plots.plots
    win.doc.undo_stack.undo()
    assert win.doc.recordings == [] and win.doc.session.recordings == []


def test_screenshot_command(tmp_path):
    import argparse

    _demo()
    from gui import app

    out = tmp_path / "shot.png"
    assert app.main(argparse.Namespace(paths=[], screenshot=str(out))) == 0
    assert out.stat().st_size > 10_000
