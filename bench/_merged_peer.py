"""The GUI benchmarks' peer: the window's recording drawn the plain pyqtgraph way, with merged
items.

One ``GraphicsLayoutWidget`` of the plot stack's size: a waveform pane (one ``PlotDataItem``
of the whole audio, ``clipToView`` and peak downsampling), a spectrogram pane (one
``ImageItem`` of the whole recording), and one plot with the channels as lanes, each offset
by its lane: one ``PlotDataItem`` (thin pens, drawn whole) for all the recorded lanes, one for
all the model lanes, one
for all the dominance curves (NaN separators, ``connect="finite"``; solid, not dotted) and one
``ScatterPlotItem`` for all the target crosses. A slider step recomputes the changed
channel's curves (:func:`gui.curves.channel_curves`, as the window does) and sets the merged
items' data again.
"""

from __future__ import annotations

from typing import Any

import numpy as np
import pyqtgraph as pg
from PySide6 import QtCore, QtWidgets

from core import acoustics
from core.preset import Preset
from gui.curves import ChannelCurves, channel_curves


class MergedPeer:
    """The peer drawing of ``win``'s current recording (see the module's docstring)."""

    def __init__(self, app: QtWidgets.QApplication, win: Any) -> None:
        self.app = app
        self.doc = win.doc
        rec = self.doc.recording
        self.channels = list(win.plots.plots)
        self.view = pg.GraphicsLayoutWidget()
        self.view.setBackground("w")
        self.view.resize(win.plots.size())
        self.wave = self.view.addPlot(row=0, col=0)
        self.spec = self.view.addPlot(row=1, col=0)
        self.lanes = self.view.addPlot(row=2, col=0)
        self.view.ci.layout.setRowStretchFactor(2, 6)
        for p in (self.wave, self.spec):
            p.setXLink(self.lanes)
            p.hideAxis("bottom")
        for p in (self.wave, self.spec, self.lanes):
            p.getViewBox().disableAutoRange()
        if rec.audio is not None:
            t = rec.t0 + np.arange(len(rec.audio)) / rec.audio_rate
            wave = pg.PlotDataItem(t, np.asarray(rec.audio, dtype=float), pen=(60, 60, 60))
            self.wave.addItem(wave)
            wave.setClipToView(True)
            wave.setDownsampling(auto=True, method="peak")
            a = float(np.max(np.abs(rec.audio))) or 1.0
            self.wave.setYRange(-a, a, padding=0)
            s = acoustics.spectrogram(rec.audio, rec.audio_rate, float(rec.t0),
                                      float(rec.end), 2000)
            image = pg.ImageItem(s.db.T, axisOrder="row-major")
            image.setRect(QtCore.QRectF(s.t0, 0.0, s.t1 - s.t0, float(s.freqs.max())))
            self.spec.addItem(image)
            self.spec.setYRange(0.0, float(s.freqs.max()), padding=0)
        self.curves: dict[str, ChannelCurves] = {}
        self.offset: dict[str, float] = {}
        self.data = pg.PlotDataItem(pen=pg.mkPen((40, 40, 40)), connect="finite")
        self.model = pg.PlotDataItem(pen=pg.mkPen((0, 90, 181)), connect="finite")
        # solid: Qt strokes a dotted line of thousands of segments ten times slower
        self.dominance = pg.PlotDataItem(pen=pg.mkPen((0, 90, 181, 120), width=1),
                                         connect="finite")
        self.crosses = pg.ScatterPlotItem(symbol="x", size=13, pen=pg.mkPen((0, 90, 181)),
                                          brush=pg.mkBrush((0, 90, 181)))
        for item in (self.dominance, self.data, self.model, self.crosses):
            self.lanes.addItem(item)
        # the merged lanes are drawn whole: pyqtgraph's clipping and downsampling presume one
        # evenly spaced series, and lanes one after the other restart their times
        lane = 0.0
        for ch in self.channels:
            c = self._curves(ch)
            values = c.observed if c.observed is not None else c.model
            lo, hi = float(np.nanmin(values)), float(np.nanmax(values))
            self.offset[ch] = lane - lo
            lane += 1.1 * (hi - lo) + 1e-3
        self.lanes.setYRange(0.0, lane, padding=0)
        self._set_all()
        self.view.show()
        for _ in range(3):
            app.processEvents()

    def _curves(self, channel: str, preset: Preset | None = None) -> ChannelCurves:
        c = channel_curves(preset or self.doc.preset, self.doc.recording, channel,
                           selected=self.doc.phoneme, with_rd=False)
        self.curves[channel] = c
        return c

    def _set_all(self) -> None:
        """Every lane's curves into the merged items."""
        def lanes(x_of: Any, y_of: Any) -> tuple[np.ndarray, np.ndarray]:
            xs, ys = [], []
            for ch in self.channels:
                c = self.curves[ch]
                y = y_of(c)
                if y is None:
                    continue
                xs += [np.asarray(x_of(c), dtype=float), [np.nan]]
                ys += [np.asarray(y, dtype=float) + self.offset[ch], [np.nan]]
            return np.concatenate(xs or [[]]), np.concatenate(ys or [[]])

        self.data.setData(*lanes(lambda c: c.times, lambda c: c.observed))
        self.model.setData(*lanes(lambda c: c.times, lambda c: c.model))
        self.dominance.setData(*lanes(lambda c: c.dom_x, lambda c: c.dom_y))
        x, y = lanes(lambda c: c.t_i, lambda c: c.targets)
        keep = np.isfinite(x)
        self.crosses.setData(x[keep], y[keep])

    def step(self, channel: str, preset: Preset | None = None) -> None:
        """A slider step on ``channel``: its curves recomputed under ``preset`` (by default
        the window's), the merged items set, the view repainted."""
        self._curves(channel, preset)
        self._set_all()
        self.app.processEvents(QtCore.QEventLoop.ProcessEventsFlag.AllEvents)

    def frame(self, x0: float, x1: float) -> None:
        """One frame of a zoom or a pan: the time range, the view repainted."""
        self.lanes.setXRange(x0, x1, padding=0)
        self.app.processEvents(QtCore.QEventLoop.ProcessEventsFlag.AllEvents)

    def close(self) -> None:
        self.view.close()
        self.view.deleteLater()
