"""The acoustic context above the channel plots: the waveform, a wide-band spectrogram and the
word and phone tiers, on the channel plots' time axis.

The waveform and the spectrogram are computed (by :mod:`core.acoustics`) for the visible span
only, at the plot's width in pixels. While the view moves, the last image is stretched with
it; it is recomputed once the view rests for :data:`RECOMPUTE_MS`, so zooming a long
recording stays fluid. Without audio the panes say so in place.
"""

from __future__ import annotations

import numpy as np
import pyqtgraph as pg
import shiboken6
from PySide6 import QtCore, QtWidgets

from core import acoustics
from core.recording import Recording

from .axes import ValueAxis
from .backdrop import PlotBackdrop
from .navigation import TimeViewBox
from .plot_items import quiet_axes
from .tiers import TierItem
from .time_curve import TimeCurve

RECOMPUTE_MS = 40
WAVE_PEN = pg.mkPen((60, 60, 60), width=1)
#: grey scale as phonetic software draws it: white silence, black energy
SPECTRO_LUT = np.linspace(255, 0, 256).astype(np.uint8)[:, None].repeat(3, axis=1)


def _pane(label: str, height: int, edges: bool = True) -> tuple[pg.PlotItem, PlotBackdrop]:
    """A pane on the time axis, and its backdrop (the axis's edge; with ``edges`` the phone
    boundaries across it)."""
    p = pg.PlotItem(viewBox=TimeViewBox(follow_y=False), axisItems={"left": ValueAxis()})
    p.hideButtons()
    p.setMenuEnabled(False)
    p.setLabel("left", label)
    p.getAxis("left").setWidth(58)
    quiet_axes(p)
    p.hideAxis("bottom")  # the time axis is under the channel plots
    p.getViewBox().disableAutoRange()  # the channel plots set the time range
    backdrop = PlotBackdrop(p.getAxis("left"), lines=False, bands=edges, edges_only=True)
    p.addItem(backdrop, ignoreBounds=True)
    p.setMaximumHeight(height)
    # the pane itself, not the plot: the top one carries the stack's title as well
    p.getViewBox().setMinimumHeight(height // 2)
    return p, backdrop


class AcousticPanes(QtCore.QObject):
    """Waveform, spectrogram and tiers of the current recording (one set per rebuild)."""

    def __init__(self, recording: Recording | None, label_map: object = None,
                 tiers: TierItem | None = None) -> None:
        super().__init__()
        self.recording = recording
        self.wave_plot, wave = _pane("audio", 90)
        self.spec_plot, spec = _pane("kHz", 160)
        self.tier_plot, _ = _pane("tiers", 60, edges=False)  # the tiers draw their own
        #: the phone boundaries drawn across the panes (the channel plots set them)
        self.edges = [wave.bands, spec.bands]
        self.tier_plot.hideAxis("left")
        self.tier_plot.showAxis("left")
        self.tier_plot.getAxis("left").setStyle(showValues=False)
        self.tier_plot.getAxis("left").setTicks([[]])
        self.tier_plot.setYRange(0, 2, padding=0)
        self.tier_plot.setMouseEnabled(x=True, y=False)
        self.wave = TimeCurve(WAVE_PEN, antialias=False)
        self.wave_plot.addItem(self.wave)
        self.image = pg.ImageItem(axisOrder="row-major")
        self.image.setLookupTable(SPECTRO_LUT)
        self.image.setLevels((-acoustics.DYNAMIC_RANGE_DB, 0.0))
        self.spec_plot.addItem(self.image)
        self.spec_plot.getAxis("left").setTicks(
            [[(f * 1000.0, f"{f:g}") for f in (0, 2, 4, 6, 8)]])
        self.tiers = TierItem() if tiers is None else tiers
        self.tier_plot.addItem(self.tiers)
        self.message = pg.TextItem("", color=(110, 110, 110), anchor=(0.5, 0.5))
        self.spec_plot.addItem(self.message, ignoreBounds=True)
        self.note: pg.TextItem | None = None  # "no audio" in the waveform's pane
        self.top_freq = acoustics.MAX_FREQ
        self._timer = QtCore.QTimer(self)
        self._timer.setSingleShot(True)
        self._timer.setInterval(RECOMPUTE_MS)
        self._timer.timeout.connect(self._when_idle)
        self.spec_plot.sigXRangeChanged.connect(lambda *_: self._timer.start())
        self.spec_plot.getViewBox().sigResized.connect(lambda *_: self._timer.start())
        self._set_recording(recording, label_map)

    @property
    def plots(self) -> list[pg.PlotItem]:
        return [self.wave_plot, self.spec_plot, self.tier_plot]

    def has_audio(self) -> bool:
        r = self.recording
        return r is not None and r.audio is not None and bool(r.audio_rate)

    def _set_recording(self, rec: Recording | None, label_map: object) -> None:
        if rec is None:
            return
        self.show_labels(rec, label_map)
        top = acoustics.MAX_FREQ
        if self.has_audio():
            top = min(top, float(rec.audio_rate) / 2)
            peak = float(np.max(np.abs(rec.audio))) or 1.0
            self.wave_plot.setYRange(-peak, peak, padding=0.05)
            self.wave_plot.getAxis("left").setTicks([[(0.0, "0")]])
            self.message.setText("")
        self.top_freq = top  # Hz: the spectrogram pane's top
        if not self.has_audio():
            self.wave_plot.setYRange(-1, 1)
            self.wave_plot.getAxis("left").setTicks([[(0.0, "0")]])
            self.message.setText("this recording has no audio")
            self.note = pg.TextItem("no audio", color=(110, 110, 110), anchor=(0.5, 0.5))
            self.wave_plot.addItem(self.note, ignoreBounds=True)
            self._place_notes(0.5 * (rec.t0 + rec.end))
        self.spec_plot.setYRange(0, top, padding=0)
        self.spec_plot.setLimits(yMin=0, yMax=top)
        self.wave_plot.setMouseEnabled(x=True, y=False)
        self.spec_plot.setMouseEnabled(x=True, y=False)

    def show_labels(self, rec: Recording, label_map: object = None) -> None:
        """The recording's words and phones on the tiers (again, after an edit)."""
        self.recording = rec
        lm = label_map if callable(label_map) else None
        self.tiers.set_tiers(
            [(w.start, w.end, w.label) for w in rec.words],
            [(s.start, s.end, s.label) for s in rec.phones],
            lambda lab: lm(lab) == "#" if lm is not None else not lab.strip())

    def _place_notes(self, t: float) -> None:
        """The "no audio" notes at time ``t`` (the middle of the view)."""
        self.message.setPos(t, self.top_freq / 2)
        if self.note is not None:
            self.note.setPos(t, 0.0)

    def link(self, master: pg.PlotItem) -> None:
        for p in self.plots:
            p.setXLink(master)

    def columns(self) -> int:
        """One spectrogram column per two pixels: the window is wider than that anyway."""
        return max(16, int(self.spec_plot.getViewBox().width()) // 2)

    def _when_idle(self) -> None:
        """Recompute once the mouse is up: changing the scene under a drag would disturb it.
        Not once the panes' plots are gone (the stack rebuilt while the timer ran)."""
        if not shiboken6.isValid(self.spec_plot) or not shiboken6.isValid(
                self.spec_plot.getViewBox()):
            return
        if QtWidgets.QApplication.mouseButtons() != QtCore.Qt.MouseButton.NoButton:
            self._timer.start()
            return
        self.recompute()

    def recompute(self) -> None:
        """The waveform and the spectrogram of the visible span at the pane's width."""
        rec = self.recording
        (x0, x1), _ = self.spec_plot.getViewBox().viewRange()
        if not self.has_audio():
            self._place_notes(0.5 * (x0 + x1))  # the words saying so stay in view
            return
        cols = self.columns()
        ts, vs = acoustics.waveform(rec.audio, float(rec.audio_rate), x0, x1, cols,
                                    t0=rec.t0)
        self.wave.setData(ts, vs)
        s = acoustics.spectrogram(rec.audio, float(rec.audio_rate), x0, x1, cols, t0=rec.t0)
        if s is None:
            self.image.clear()
            return
        self.image.setImage(s.db.T, autoLevels=False)
        self.image.setRect(QtCore.QRectF(s.t0, 0.0, s.t1 - s.t0, s.f_max))
        self.spectrum = s

    def image_extent(self) -> tuple[float, float]:
        """(start, end) in s of the spectrogram image drawn now."""
        r = self.image.mapRectToParent(self.image.boundingRect())
        return float(r.left()), float(r.right())

