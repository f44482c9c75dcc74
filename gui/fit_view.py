"""A closer look at a refinement on the selected recording and channel, on demand: the
residuals (data − model) of the proposal and of the current values, and a comparison of the
previous accepted values, the current values and the proposal as three curves."""

from __future__ import annotations

import numpy as np
import pyqtgraph as pg
from PySide6 import QtCore, QtGui, QtWidgets

from core import metrics
from core.preset import Preset

from .document import ALL, Document

#: (name, pen) of the curves, in the order of the legend
PENS = {
    "recorded": pg.mkPen((20, 20, 20), width=1.5),
    "previous accepted": pg.mkPen((150, 150, 150), width=2, style=QtCore.Qt.PenStyle.DotLine),
    "current": pg.mkPen((0, 90, 200), width=2),
    "proposal": pg.mkPen((140, 40, 160), width=2, style=QtCore.Qt.PenStyle.DashLine),
}


def previous_accepted(doc: Document) -> Preset | None:
    """The values before the last accepted refinement (None if none was accepted)."""
    accepted = [e for e in doc.history() if e.accepted]
    return accepted[-1].seed_preset() if accepted else None


class FitView(QtWidgets.QDialog):
    """Two plots over the selected channel: the compared curves and the residuals; each
    shown on demand (:meth:`show_compare`, :meth:`show_residuals`)."""

    #: the window was closed (the buttons that opened it go up)
    closed = QtCore.Signal()

    def __init__(self, doc: Document, parent: QtWidgets.QWidget | None = None) -> None:
        super().__init__(parent)
        self.doc = doc
        self.setObjectName("fit_view")
        self.setWindowTitle("Refinement: compare and residuals")
        self.compare = pg.PlotWidget()
        self.compare.setObjectName("compare_plot")
        self.compare_legend = self.compare.addLegend(
            offset=(10, 5), brush=pg.mkBrush(255, 255, 255, 210))
        self.residuals = pg.PlotWidget()
        self.residuals.setObjectName("residual_plot")
        self.residual_legend = self.residuals.addLegend(
            offset=(10, 5), brush=pg.mkBrush(255, 255, 255, 210))
        self.residuals.addLine(y=0, pen=pg.mkPen((180, 180, 180)))
        # one time axis, kept by value: pyqtgraph's own X link maps through the plots'
        # pixels, and a hidden plot's stale geometry cut the other's axis short
        self._syncing = False
        self._shown_on: object = None  # the recording whose span the axis was set to
        for src, dst in ((self.compare, self.residuals), (self.residuals, self.compare)):
            src.getViewBox().sigXRangeChanged.connect(
                lambda _vb, rng, dst=dst: self._follow(dst, rng))
        self.curves = {name: self.compare.plot([], [], pen=pen, name=name)
                       for name, pen in PENS.items()}
        self.span = pg.LinearRegionItem(movable=False, brush=pg.mkBrush(255, 200, 80, 40),
                                        pen=pg.mkPen(None))
        self.span.setZValue(-10)
        self.compare.addItem(self.span)
        self.residual_curves = {
            name: self.residuals.plot([], [], pen=PENS[name], name=f"data \u2212 {name}")
            for name in ("current", "proposal")}
        for plot, what in ((self.compare, "value (mm)"),
                           (self.residuals, "data \u2212 model (mm)")):
            plot.setLabel("left", what)
            plot.setLabel("bottom", "time (s)")
        self.note = QtWidgets.QLabel("")
        lay = QtWidgets.QVBoxLayout(self)
        lay.addWidget(self.note)
        lay.addWidget(self.compare, 3)
        lay.addWidget(self.residuals, 2)
        self.resize(900, 600)
        self._visible = {"compare": False, "residuals": False}
        doc.changed.connect(self._on_changed)
        doc.selectionChanged.connect(self._on_changed)
        doc.recordingsChanged.connect(self.refresh)
        doc.historyChanged.connect(self.refresh)

    # -- on demand ------------------------------------------------------------------------
    def show_compare(self, on: bool) -> None:
        self._show("compare", on)

    def show_residuals(self, on: bool) -> None:
        self._show("residuals", on)

    def _show(self, which: str, on: bool) -> None:
        self._visible[which] = on
        self.compare.setVisible(self._visible["compare"])
        self.residuals.setVisible(self._visible["residuals"])
        if any(self._visible.values()):
            self.refresh()
            self.show()
            self.raise_()
        else:
            self.hide()

    def closeEvent(self, ev: QtGui.QCloseEvent) -> None:  # noqa: N802 (Qt API)
        self._visible = {"compare": False, "residuals": False}
        self.closed.emit()
        super().closeEvent(ev)

    def _follow(self, dst: pg.PlotWidget, rng: tuple[float, float]) -> None:
        if not self._syncing:
            self._syncing = True
            try:
                dst.setXRange(*rng, padding=0)
            finally:
                self._syncing = False

    def _show_span(self, rec: object, t0: float, t1: float) -> None:
        """Another recording: both plots show all of it (a zoom is kept while it stays)."""
        if rec is not self._shown_on:
            self._shown_on = rec
            self.compare.setXRange(t0, t1, padding=0.01)
            self.residuals.setXRange(t0, t1, padding=0.01)

    # -- drawing ------------------------------------------------------------------------
    def _on_changed(self, phoneme: str = "", channel: str = ALL) -> None:  # noqa: ARG002
        if channel in (ALL, self.doc.channel):  # the curves are the selected channel's
            self.refresh()

    def presets(self) -> dict[str, Preset | None]:
        """The values each curve draws (None: nothing to draw)."""
        prop = self.doc.proposal
        return {"previous accepted": previous_accepted(self.doc), "current": self.doc.preset,
                "proposal": None if prop is None else prop.proposal}

    def refresh(self) -> None:
        if not self.isVisible() and not any(self._visible.values()):
            return
        rec, ch = self.doc.recording, self.doc.channel
        data = None if rec is None else rec.channels.get(ch)
        if rec is None or data is None:
            for c in [*self.curves.values(), *self.residual_curves.values()]:
                c.setData([], [])
            self.note.setText("No recording with this channel is selected.")
            return
        t = np.asarray(rec.times, float)
        y = np.asarray(data, float)
        self._show_span(rec, float(rec.t0), float(rec.end))
        self.curves["recorded"].setData(t, y, connect="finite")
        missing = []
        for name, preset in self.presets().items():
            if preset is None:
                self.curves[name].setData([], [])
                if name in self.residual_curves:
                    self.residual_curves[name].setData([], [])
                missing.append(name)
                continue
            model = metrics.predicted_channel(preset, rec, ch)
            self.curves[name].setData(t, model, connect="finite")
            if name in self.residual_curves:
                self.residual_curves[name].setData(t, y - model, connect="finite")
        span = self.doc.pairs[self.doc.current][0].fit_span
        self.span.setVisible(span is not None)
        if span is not None:
            self.span.setRegion(span)
        self.compare.setTitle(f"{rec.path.name}: {ch} (mm)"
                              + ("; shaded: the fitted span" if span is not None else ""))
        self.residuals.setTitle(f"residuals, data \u2212 model: {ch} (mm)")
        self.note.setText(f"channel {ch} of {rec.path.name}"
                          + (f"; no {' and no '.join(missing)} values to draw" if missing
                             else ""))
