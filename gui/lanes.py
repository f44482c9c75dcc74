"""Kinematic lanes under the channel plots, and gesture landmarks on them.

:class:`ChannelLanes`: a channel's velocity and acceleration lanes (optional, View menu),
data and model alike: the data's by :func:`core.kinematics.velocity` of what the channel
plot draws (filtered when the session filters), the model's from its exact derivatives
(:func:`core.kinematics.model_kinematics`). :class:`SpeedLane`: a sensor's tangential
velocity. :class:`GestureMarks`: the landmarks of :func:`core.kinematics.find_gesture` in
the span around the chosen phone, drawn on a channel plot for data and model, with labels.
"""

from __future__ import annotations

from collections.abc import Mapping, Sequence
from typing import Any

import numpy as np
import pyqtgraph as pg
from PySide6 import QtGui

from core import kinematics
from core.recording import Recording, Segment

from .axes import TimeAxis, ValueAxis
from .document import Document
from .navigation import TimeViewBox
from .plot_items import DATA_PEN, MODEL_PEN, quiet_axes
from .time_curve import TimeCurve

#: the least height (px) of a lane's data area (a channel plot's is 80)
MIN_LANE_PX = 60
#: how far (s) before and after the chosen phone its gesture is looked for
GESTURE_PAD_S = 0.15
#: the landmarks' labels, in order (:meth:`core.kinematics.Gesture.landmarks`)
LANDMARKS = ("onset", "pv", "max", "release", "offset")

LABEL_FONT = QtGui.QFont()
LABEL_FONT.setPointSizeF(7.5)

_UNITS = {"v": "mm/s", "a": "mm/s\u00b2"}
_NAMES = {"v": "velocity", "a": "acceleration"}


def lane_plot(label: str, unit: str, tip: str) -> pg.PlotItem:
    """An empty lane on the time axis of the channel plots, its value axis titled
    "``label`` (``unit``)", or ``label`` alone where the lane is too low for it."""
    plot = pg.PlotItem(viewBox=TimeViewBox(), axisItems={"left": ValueAxis(),
                                                         "bottom": TimeAxis()})
    full = f"{label} ({unit})"
    plot.setLabel("left", full)
    axis = plot.getAxis("left")
    plot.getViewBox().sigResized.connect(
        lambda *_: axis.fit_title(full, label, plot.getViewBox().height()))
    plot.getAxis("left").setWidth(58)
    plot.getAxis("left").setToolTip(tip)
    plot.hideButtons()
    quiet_axes(plot)
    plot.getViewBox().setMinimumHeight(MIN_LANE_PX)
    return plot


class ChannelLanes:
    """The velocity (``"v"``) and acceleration (``"a"``) lanes of one channel, each with the
    data's curve and the model's."""

    def __init__(self, doc: Document, channel: str, kinds: Sequence[str]) -> None:
        self.doc, self.channel = doc, channel
        self.plots: dict[str, pg.PlotItem] = {}
        #: the model's velocity and acceleration drawn (the landmarks reuse them)
        self.model_v: np.ndarray | None = None
        self.model_a: np.ndarray | None = None
        self.data: dict[str, TimeCurve] = {}
        self.model: dict[str, TimeCurve] = {}
        for k in kinds:
            plot = lane_plot(f"{channel} {k}", _UNITS[k],
                             f"{channel}: {_NAMES[k]} ({_UNITS[k]}) of the data (black) and "
                             "of the model (blue, its exact derivative)")
            self.data[k], self.model[k] = TimeCurve(DATA_PEN), TimeCurve(MODEL_PEN)
            for item in (self.data[k], self.model[k]):
                plot.addItem(item)
                item.setZValue(10)
            plot.getViewBox().fit_items = [self.data[k], self.model[k]]
            plot.addLine(y=0, pen=pg.mkPen((150, 150, 150, 120), width=1))
            self.plots[k] = plot

    def redraw(self, structure: bool = False) -> None:
        """The model's curves (every change), and the data's too with ``structure``."""
        rec = self.doc.recording
        if rec is None or self.channel not in rec.channels:
            for c in (*self.data.values(), *self.model.values()):
                c.setData([], [])
            self.model_v = self.model_a = None
            return
        t = rec.times
        if structure:
            x = rec.channels[self.channel]
            derivs = {"v": kinematics.velocity(t, x)}
            if "a" in self.data:
                derivs["a"] = kinematics.acceleration(t, x)
            for k, c in self.data.items():
                c.setData(t, derivs[k])
        _, v, a = kinematics.model_kinematics(self.doc.preset, rec, self.channel)
        self.model_v, self.model_a = v, a
        for k, c in self.model.items():
            c.setData(t, v if k == "v" else a)
        for plot in self.plots.values():  # refit the values only when the curves leave them
            vb = plot.getViewBox()
            vb.fit_y() if structure else vb.keep_in_view()


class SpeedLane:
    """One sensor's tangential velocity (mm/s), from its (filtered) positions."""

    def __init__(self, doc: Document, sensor: str) -> None:
        self.doc, self.sensor = doc, sensor
        self.plot = lane_plot(f"{sensor} speed", "mm/s",
                              f"tangential velocity of sensor {sensor} (mm/s): the speed "
                              "of its movement in space")
        self.curve = TimeCurve(DATA_PEN)
        self.plot.addItem(self.curve)
        self.plot.getViewBox().fit_items = [self.curve]

    def redraw(self) -> None:
        rec = self.doc.recording
        if rec is None or self.sensor not in rec.sensors:
            self.curve.setData([], [])
            return
        self.curve.setData(rec.times, kinematics.sensor_speed(rec, self.sensor))
        self.plot.getViewBox().fit_y()


def gesture_segment(doc: Document, picked: int | None) -> tuple[int, Segment] | None:
    """The phone whose gesture is looked for: the one picked (a target pressed, a phone
    clicked on a tier or a band: see :meth:`gui.plots.PlotStack.on_selection`, which
    forgets it when another phoneme is selected), else the selected phoneme's phone at the
    cursor, else its first."""
    rec = doc.recording
    if rec is None:
        return None
    phones = rec.phones
    name = doc.preset.name_of
    if picked is not None and 0 <= picked < len(phones):
        return picked, phones[picked]
    mine = [(k, s) for k, s in enumerate(phones) if name(s.label) == doc.phoneme]
    at = [(k, s) for k, s in mine if s.start <= doc.cursor_time < s.end]
    return (at or mine or [None])[0]


def gesture_span(rec: Recording, seg: Segment) -> tuple[float, float]:
    """The span (s) a phone's gesture is looked for in: the phone and
    :data:`GESTURE_PAD_S` on each side, inside the recording."""
    return (max(float(rec.t0), seg.start - GESTURE_PAD_S),
            min(float(rec.end), seg.end + GESTURE_PAD_S))


class GestureMarks:
    """The landmarks of the data's and the model's gesture on one channel plot: a marker
    and a label (onset, pv, max, release, offset) at each landmark found. Its items are
    made when landmarks are first shown: a plot without them carries none."""

    PENS = {"data": DATA_PEN, "model": MODEL_PEN}

    def __init__(self, plot: pg.PlotItem) -> None:
        self.plot = plot
        self.scatter: dict[str, pg.ScatterPlotItem] = {}
        self.labels: dict[str, list[pg.TextItem]] = {"data": [], "model": []}
        self.gestures: dict[str, kinematics.Gesture] = {}

    def _scatter(self, who: str) -> pg.ScatterPlotItem:
        if who not in self.scatter:
            pen = self.PENS[who]
            s = pg.ScatterPlotItem(symbol="t" if who == "data" else "o", size=9,
                                   pen=pen, brush=pg.mkBrush(pen.color()))
            s.setZValue(20)
            self.plot.addItem(s, ignoreBounds=True)
            self.scatter[who] = s
        return self.scatter[who]

    def points(self, who: str) -> np.ndarray:
        """The times (s) of the ``who`` (data, model) landmarks drawn."""
        s = self.scatter.get(who)
        x = None if s is None else s.getData()[0]
        return np.zeros(0) if x is None else np.asarray(x, dtype=float)

    def clear(self) -> None:
        if not self.gestures:
            return
        for s in self.scatter.values():
            s.setData([], [])
        for items in self.labels.values():
            for item in items:
                item.setVisible(False)
        self.gestures = {}

    def show(self, times: np.ndarray, curves: dict[str, tuple[np.ndarray, np.ndarray]],
             span: tuple[float, float], share: float) -> dict[str, kinematics.Gesture]:
        """Find and draw the gestures of ``curves`` (``who -> (positions, velocity)``)."""
        self.clear()
        for who, (x, v) in curves.items():
            g = kinematics.find_gesture(times, x, v, span, share)
            self.gestures[who] = g
            found = [(lab, t) for lab, t in zip(LANDMARKS, g.landmarks().values(),
                                                strict=True) if t is not None]
            ts = np.asarray([t for _, t in found], dtype=float)
            ys = np.interp(ts, times, x) if ts.size else ts
            self._scatter(who).setData(ts, ys)
            items = self.labels[who]
            while len(items) < len(found):
                item = pg.TextItem(color=self.PENS[who].color(),
                                   anchor=(0.5, 1.1) if who == "data" else (0.5, -0.1))
                item.setFont(LABEL_FONT)
                item.setZValue(21)
                self.plot.addItem(item, ignoreBounds=True)
                items.append(item)
            for item, (lab, t), y in zip(items, found, ys, strict=False):
                item.setText(lab)
                item.setPos(t, y)
                item.setVisible(True)
        return self.gestures


def show_landmarks(doc: Document, plots: Mapping[str, Any],
                   lanes: Mapping[str, ChannelLanes], picked: int | None, share: float,
                   shown: bool = True) -> str:
    """Draw the landmarks of the chosen phone (:func:`gesture_segment`; ``shown`` False:
    none) on the selected channel's plot (``plots``: channel -> its
    :class:`gui.channel_plot.ChannelPlot`), clear the others', and say in words what its
    data and model miss ("" when none are shown). The model's velocity is the one its
    velocity lane drew, where it has one."""
    rec = doc.recording
    chosen = gesture_segment(doc, picked) if shown else None
    cp = plots.get(doc.channel)
    for ch, other in plots.items():
        if ch != doc.channel or chosen is None:
            other.marks.clear()
    if not shown:
        return ""
    if chosen is None or rec is None or cp is None or cp.curves is None:
        return f"landmarks: no phone of {doc.phoneme or '-'} on {doc.channel} here"
    _, seg = chosen
    span = gesture_span(rec, seg)
    t = rec.times
    curves = {}
    if cp.curves.observed is not None:
        curves["data"] = (cp.curves.observed, kinematics.velocity(t, cp.curves.observed))
    lane = lanes.get(doc.channel)
    v = lane.model_v if lane is not None and lane.model_v is not None else \
        kinematics.model_kinematics(doc.preset, rec, doc.channel)[1]
    curves["model"] = (cp.curves.model, v)
    gestures = cp.marks.show(t, curves, span, share)
    return landmarks_text(seg.label, span, doc.channel, gestures, share)


def landmarks_text(phone: str, span: tuple[float, float], channel: str,
                   gestures: dict[str, kinematics.Gesture], share: float) -> str:
    """The status line's account of the landmarks: what is missing, and why."""
    head = (f"landmarks of {phone} ({span[0]:.3f}\u2013{span[1]:.3f} s) on {channel} at "
            f"{share:.0%} of peak velocity")
    parts = [f"{who}: {g.missing}" if g.missing else f"{who}: all found"
             for who, g in gestures.items()]
    return f"{head}: " + "; ".join(parts)
