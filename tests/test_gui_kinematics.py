"""The window's signal filter, raw overlay, kinematic lanes and gesture landmarks, driven
through its menus, dialogs and the mouse on the real HPRC sentence."""

from __future__ import annotations

import time

import numpy as np
import pytest
from PySide6 import QtCore, QtGui, QtWidgets

from core import kinematics
from core.conditioning import LowPass, filtered_recording
from gui.lanes import MIN_LANE_PX, gesture_span
from gui.signal_filter import FilterDialog, SetLowPass
from tests.gui_support import (
    make_window,
    mouse_drag,
    mouse_move_gap_s,
    send_mouse,
    settle,
    view_to_widget,
)

pytestmark = pytest.mark.usefixtures("isolated_settings")


def _filter_dialog(qtbot, win) -> FilterDialog:
    win.action_set["signal_filter"].trigger()
    dlg = win.findChild(FilterDialog)
    assert dlg is not None and dlg.isVisible()
    qtbot.addWidget(dlg)
    return dlg


def _type(qtbot, box: QtWidgets.QAbstractSpinBox, text: str) -> None:
    box.setFocus()
    box.selectAll()
    qtbot.keyClicks(box, text)


def test_signal_filter_is_one_undo_step_and_everything_follows(qtbot):
    win = make_window(qtbot)
    doc, cp = win.doc, win.plots.plots["LO"]
    raw = doc.recording
    raw_lo = cp.observed.yData.copy()
    assert win.errors.data_label.text() == "Data: raw"
    dlg = _filter_dialog(qtbot, win)
    dlg.enabled.setChecked(True)
    _type(qtbot, dlg.cutoff, "60")  # above the recording's 50 Hz Nyquist frequency
    qtbot.mouseClick(dlg.findChild(QtWidgets.QDialogButtonBox).buttons()[0],
                     QtCore.Qt.MouseButton.LeftButton)
    assert dlg.isVisible() and doc.session.lowpass is None and doc.undo_stack.count() == 0
    assert "cutoff 60 Hz" in dlg.problem.text() and "100 Hz sampling" in dlg.problem.text()
    _type(qtbot, dlg.cutoff, "12")
    _type(qtbot, dlg.order, "9")
    dlg.accept()
    assert "order must be a whole number from 1 to 8, not 9" in dlg.problem.text()
    _type(qtbot, dlg.order, "4")
    dlg.accept()
    assert not dlg.isVisible() and doc.session.lowpass == LowPass(12, 4)
    assert doc.undo_stack.count() == 1
    cp = win.plots.plots["LO"]
    want = filtered_recording(raw, LowPass(12, 4)).channels["LO"]
    assert np.allclose(cp.observed.yData, want) and not np.allclose(want, raw_lo)
    assert win.errors.data_label.text() == "Data: filtered 12 Hz, order 4"
    rmse, _, _ = win.error_table.channel_error("LO")
    assert rmse == pytest.approx(np.sqrt(np.mean((cp.curves.model - want) ** 2)))
    # the raw data on demand, faint, under the filtered
    assert cp.raw is None or not cp.raw.isVisible()
    win.action_set["show_raw"].trigger()
    assert cp.raw.isVisible() and np.array_equal(cp.raw.yData, raw_lo)
    win.undo()
    cp = win.plots.plots["LO"]
    assert doc.session.lowpass is None and np.array_equal(cp.observed.yData, raw_lo)
    assert win.errors.data_label.text() == "Data: raw"
    assert cp.raw is None or not cp.raw.isVisible()  # nothing else to draw: the data are raw


def _drag_target(win, cp, k: int, dy_px: float) -> None:
    pos = cp.crosses.item.pos_of(k)
    on = view_to_widget(win.plots, cp.plot, pos.x(), pos.y())
    time.sleep(mouse_move_gap_s())
    send_mouse(win.plots.viewport(), QtCore.QEvent.Type.MouseMove, on,
               QtCore.Qt.MouseButton.NoButton)
    QtWidgets.QApplication.processEvents()
    mouse_drag(win.plots.viewport(), on, on + QtCore.QPointF(0, dy_px))


def test_velocity_and_acceleration_lanes_show_data_and_the_exact_model(qtbot):
    win = make_window(qtbot)
    doc = win.doc
    assert win.plots.lane_plots() == []  # off by default: the stack is as it was
    win.action_set["show_velocity"].trigger()
    win.action_set["show_acceleration"].trigger()
    rec, t = doc.recording, doc.recording.times
    lanes = win.plots.lanes["LO"]
    assert set(lanes.plots) == {"v", "a"} and len(win.plots.lanes) == len(win.plots.plots)
    x = rec.channels["LO"]
    assert np.allclose(lanes.data["v"].yData, kinematics.velocity(t, x), equal_nan=True)
    assert np.allclose(lanes.data["a"].yData, kinematics.acceleration(t, x), equal_nan=True)
    _, v, a = kinematics.model_kinematics(doc.preset, rec, "LO")
    assert np.allclose(lanes.model["v"].yData, v) and np.allclose(lanes.model["a"].yData, a)
    # the lanes share the time axis, under their channel, and the last has the time axis
    assert all(p.getViewBox().linkedView(0) is not None for p in win.plots.lane_plots())
    settle()
    # a target dragged: the model's velocity follows at once
    cp = win.plots.plots["LO"]
    k = cp.curves.phonemes.index("B")
    _drag_target(win, cp, k, -40)
    assert doc.undo_stack.count() == 1
    _, v2, _ = kinematics.model_kinematics(doc.preset, rec, "LO")
    assert not np.allclose(v2, v) and np.allclose(win.plots.lanes["LO"].model["v"].yData, v2)
    win.action_set["show_acceleration"].trigger()
    assert set(win.plots.lanes["LO"].plots) == {"v"}
    win.action_set["show_velocity"].trigger()
    assert win.plots.lane_plots() == []


def test_lane_titles_carry_their_units_where_the_lane_has_the_room(qtbot):
    win = make_window(qtbot)
    win.resize(1600, 1600)
    for name in ("show_velocity", "show_acceleration", "show_speed"):
        win.action_set[name].trigger()
    settle()
    lanes = win.plots.lanes["LO"]
    speed = win.plots.speed_lanes[0]
    titles = {lanes.plots["v"]: ("LO v (mm/s)", "LO v"),
              lanes.plots["a"]: ("LO a (mm/s\u00b2)", "LO a"),
              speed.plot: (f"{speed.sensor} speed (mm/s)", f"{speed.sensor} speed")}
    for plot, (full, short) in titles.items():
        axis = plot.getAxis("left")
        height = plot.getViewBox().height()
        assert axis.label.toPlainText().strip() in (full, short)
        # the rotated title is no longer than its lane is high
        assert axis.label.boundingRect().width() <= height + 8, (full, height)
        # given the room, the unit is there; without it, the short title
        plot.getViewBox().setMinimumHeight(300)
        settle()
        assert axis.label.toPlainText().strip() == full, plot.getViewBox().height()
        axis.fit_title(full, short, 20.0)
        assert axis.label.toPlainText().strip() == short


def _lane_titles(win) -> dict:
    """Each lane shown, with its value axis's title with the unit and without."""
    titles = {}
    for ch, lanes in win.plots.lanes.items():
        for k, plot in lanes.plots.items():
            unit = "mm/s" if k == "v" else "mm/s\u00b2"
            titles[plot] = (f"{ch} {k} ({unit})", f"{ch} {k}")
    for lane in win.plots.speed_lanes:
        titles[lane.plot] = (f"{lane.sensor} speed (mm/s)", f"{lane.sensor} speed")
    return titles


def _shown_titles(win, width: int, height: int) -> dict:
    """The window resized to ``width`` x ``height``: each lane's title shown (the title
    item's text, as drawn), its bare form, its lane's height and the room its title with the
    unit takes (rotated, with :meth:`gui.axes.ValueAxis.fit_title`'s margin)."""
    win.resize(width, height)
    for _ in range(3):
        settle()
    assert (win.width(), win.height()) == (width, height)
    shown = {}
    for plot, (full, short) in _lane_titles(win).items():
        axis = plot.getAxis("left")
        room = plot.getViewBox().height()
        need = QtGui.QFontMetricsF(axis.label.font()).horizontalAdvance(full) + 4
        shown[full] = (axis.label.toPlainText().strip(), short, room, need)
    return shown


@pytest.mark.parametrize("kinds", [("show_velocity", "show_acceleration"), ("show_speed",)])
def test_lane_titles_follow_the_window_height_units_given_room_else_the_bare_name(
        qtbot, kinds):
    """Only the window resized: tall, every lane is titled with its unit ("LO v (mm/s)",
    "LO a (mm/s\u00b2)", "TR speed (mm/s)"); at 1366 x 768 the lanes are at their least
    height, too low for that, and show the bare name ("LO v"); tall again, the units are
    back."""
    win = make_window(qtbot)
    for name in kinds:
        win.action_set[name].trigger()
    assert _lane_titles(win)
    for size, with_units in (((1600, 3000), True), ((1366, 768), False),
                             ((1600, 3000), True)):
        for full, (text, short, room, need) in _shown_titles(win, *size).items():
            assert (need <= room) == with_units, (size, full, room, need)
            assert text == (full if with_units else short), (size, room)
            if not with_units:
                assert room == pytest.approx(MIN_LANE_PX), (size, full)


def test_sensor_speed_lanes(qtbot):
    win = make_window(qtbot)
    win.action_set["show_speed"].trigger()
    rec = win.doc.recording
    lanes = {lane.sensor: lane for lane in win.plots.speed_lanes}
    assert set(lanes) == set(rec.sensors)
    assert np.allclose(lanes["LL"].curve.yData, kinematics.sensor_speed(rec, "LL"))
    win.doc.undo_stack.push(SetLowPass(win.doc, None, LowPass(10, 2)))
    lanes = {lane.sensor: lane for lane in win.plots.speed_lanes}
    smooth = kinematics.sensor_speed(filtered_recording(rec, LowPass(10, 2)), "LL")
    assert np.allclose(lanes["LL"].curve.yData, smooth)


def _click_phone(win, cp, seg) -> None:
    vb = cp.plot.getViewBox()
    y = float(np.mean(vb.viewRange()[1]))
    at = view_to_widget(win.plots, cp.plot, seg.mid, y + 0.3 * np.ptp(vb.viewRange()[1]))
    time.sleep(mouse_move_gap_s())
    for kind, buttons in ((QtCore.QEvent.Type.MouseMove, QtCore.Qt.MouseButton.NoButton),
                          (QtCore.QEvent.Type.MouseButtonPress, QtCore.Qt.MouseButton.LeftButton),
                          (QtCore.QEvent.Type.MouseButtonRelease,
                           QtCore.Qt.MouseButton.NoButton)):
        send_mouse(win.plots.viewport(), kind, at, buttons)
    QtWidgets.QApplication.processEvents()


def _marks(cp, who: str) -> np.ndarray:
    return cp.marks.points(who)


def test_gesture_landmarks_of_a_clicked_phone_for_data_and_model(qtbot):
    win = make_window(qtbot)
    doc, rec = win.doc, win.doc.recording
    win.action_set["show_landmarks"].trigger()
    cp = win.plots.plots["LO"]
    b = next(s for s in rec.phones if s.label == "B")
    _click_phone(win, cp, b)
    assert doc.phoneme == "B" and doc.channel == "LO"
    t, span = rec.times, gesture_span(rec, b)
    want = kinematics.find_gesture(t, rec.channels["LO"],
                                   kinematics.velocity(t, rec.channels["LO"]), span)
    assert np.allclose(_marks(cp, "data"), list(want.landmarks().values()))
    f, v, _ = kinematics.model_kinematics(doc.preset, rec, "LO")
    model = kinematics.find_gesture(t, f, v, span)
    assert np.allclose(_marks(cp, "model"), list(model.landmarks().values()))
    labels = [item.textItem.toPlainText() for item in cp.marks.labels["data"]
              if item.isVisible()]
    assert labels == ["onset", "pv", "max", "release", "offset"]
    assert "landmarks of B" in win.status.currentMessage()
    # the threshold: at half the peak velocity the onset comes later
    win.action_set["landmark_share"].trigger()
    dlg = win.findChild(QtWidgets.QInputDialog, "landmark_share")
    dlg.setIntValue(50)
    dlg.accept()
    assert win.plots.landmark_share == 0.5
    assert _marks(cp, "data")[0] > want.onset
    # a phone whose gesture starts before its span: the missing landmark is said, not drawn
    first = rec.phones[0]
    _click_phone(win, cp, first)
    g = kinematics.find_gesture(t, rec.channels["LO"], kinematics.velocity(
        t, rec.channels["LO"]), gesture_span(rec, first), 0.5)
    assert g.missing and g.missing in win.status.currentMessage()
    found = [m for m in g.landmarks().values() if m is not None]
    assert np.allclose(_marks(cp, "data"), found)
    # a phone clicked on the tier pane is the chosen one, whatever phoneme is selected
    k = next(k for k, s in enumerate(rec.phones) if s.label == "P")
    tiers = win.plots.acoustic.plots[-1]
    y = float(np.mean(tiers.getViewBox().viewRange()[1]))
    send_at = view_to_widget(win.plots, tiers, rec.phones[k].mid, y)
    for kind, buttons in ((QtCore.QEvent.Type.MouseButtonPress, QtCore.Qt.MouseButton.LeftButton),
                          (QtCore.QEvent.Type.MouseButtonRelease,
                           QtCore.Qt.MouseButton.NoButton)):
        send_mouse(win.plots.viewport(), kind, send_at, buttons)
    QtWidgets.QApplication.processEvents()
    assert win.plots.picked == k and "landmarks of P" in win.status.currentMessage()
    # another phoneme selected (the Parameters panel): its own phone
    doc.select("M", "LO")
    assert "landmarks of M" in win.status.currentMessage()
    win.action_set["show_landmarks"].trigger()
    assert _marks(cp, "data").size == 0 and _marks(cp, "model").size == 0


def test_a_recording_added_under_a_filter_it_cannot_take_stays_raw_and_says_so(qtbot):
    from gui.commands import AddRecording
    from tests.gui_support import hprc_recording, mocha_recording

    win = make_window(qtbot, recordings=[mocha_recording()])
    doc = win.doc
    doc.undo_stack.push(SetLowPass(doc, None, LowPass(60, 4)))  # 500 Hz MOCHA takes it
    assert doc.recordings[0].lowpass == LowPass(60, 4)
    ref, rec = doc.session.open_recording(hprc_recording().path)
    doc.undo_stack.push(AddRecording(doc, ref, rec))
    added = doc.recordings[1]
    assert added.lowpass is None and np.array_equal(added.channels["LO"], rec.channels["LO"])
    assert any("cutoff 60 Hz" in w and "stay raw" in w for w in added.warnings)
    doc.set_current(1)
    qtbot.waitUntil(lambda: "cutoff 60 Hz" in win.status.currentMessage(), timeout=2000)
    win.undo()  # the recording goes
    win.undo()  # the filter goes
    win.undo(redo=True)
    win.undo(redo=True)  # both again: the filter where it applies, raw where it does not
    assert [r.lowpass for r in doc.recordings] == [LowPass(60, 4), None]
    assert sum("cutoff 60 Hz" in w for w in doc.recordings[1].warnings) == 1
    # the dialog refuses a filter the recordings cannot all take
    dlg = _filter_dialog(qtbot, win)
    _type(qtbot, dlg.cutoff, "55")
    dlg.accept()
    assert dlg.isVisible() and ref.id in dlg.problem.text()
    assert doc.session.lowpass == LowPass(60, 4)
