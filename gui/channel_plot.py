"""One channel's plot of the current recording: its data, model, dominances, target crosses
and segmentation, and the overlaid recordings and the refinement's proposal.

The plot keeps one item per kind of curve and updates it with ``setData``: all its dominance
curves are one :class:`gui.time_curve.TimeCurve` with NaN separators, the segmentation, the
grid and the rest line one :class:`gui.backdrop.PlotBackdrop` item, the target crosses one
item too (kept by :class:`gui.targets.TargetCrosses`). :class:`gui.plots.PlotStack` stacks
the plots on one time axis and redraws only the plot of the channel that changed.
"""

from __future__ import annotations

import numpy as np
import pyqtgraph as pg
from PySide6 import QtCore

from core.params import CHANNELS
from core.recording import Recording

from .axes import TimeAxis, ValueAxis
from .backdrop import PlotBackdrop
from .curves import ChannelCurves, align_offset, channel_curves, segment_arrays
from .document import Document
from .lanes import GestureMarks
from .navigation import TimeViewBox
from .plot_items import (
    DATA_PEN,
    DOM_PEN,
    MODEL_PEN,
    OVERLAY_DATA_PEN,
    OVERLAY_MODEL_PEN,
    PROPOSAL_PEN,
    RAW_PEN,
    RD_PEN,
    SEL_PEN,
    quiet_axes,
)
from .targets import MIN_TARGET_SPACING_PX, TargetCrosses
from .time_curve import InViewRuns, TimeCurve


class ChannelPlot(QtCore.QObject):
    """One channel's plot of the current recording (and its overlays)."""

    def __init__(self, doc: Document, channel: str) -> None:
        super().__init__()
        self.doc = doc
        self.channel = channel
        self.plot = pg.PlotItem(viewBox=TimeViewBox(),
                                axisItems={"left": ValueAxis(), "bottom": TimeAxis()})
        self.plot.setMenuEnabled(True)
        self.plot.setLabel("left", f"{channel} (mm)")
        self.plot.getViewBox().sigResized.connect(lambda *_: self._fit_label())
        self.plot.getAxis("left").setWidth(58)
        self.plot.getAxis("left").setToolTip(CHANNELS.get(channel, channel))
        self.plot.hideButtons()
        quiet_axes(self.plot)
        #: the segmentation's bands, the grid, the rest line and the value axis's edge
        self.backdrop = PlotBackdrop(self.plot.getAxis("left"))
        self.plot.addItem(self.backdrop, ignoreBounds=True)
        self.bands = self.backdrop.bands
        self.dominance = TimeCurve(DOM_PEN, antialias=False)
        self.rd = TimeCurve(RD_PEN, antialias=False)
        self.selected_dom = TimeCurve(SEL_PEN, antialias=False)
        self.observed = TimeCurve(DATA_PEN)
        self.model = TimeCurve(MODEL_PEN)
        self.proposal = TimeCurve(PROPOSAL_PEN)
        #: the raw data under the filtered (where the session filters), made on demand
        self.raw: TimeCurve | None = None
        self.show_raw = False
        for item in (self.dominance, self.rd, self.selected_dom):
            self.plot.addItem(item, ignoreBounds=True)  # the range follows data and model
            item.setZValue(1)
        #: the dominance curves' runs in view (see :class:`InViewRuns`)
        self.runs = {name: InViewRuns(getattr(self, name))
                     for name in ("dominance", "rd", "selected_dom")}
        self.plot.sigXRangeChanged.connect(lambda _vb, r: self._show_runs(*r))
        self.overlay_items: list[tuple[TimeCurve, TimeCurve]] = []
        for item in (self.observed, self.model, self.proposal):
            self.plot.addItem(item)
            item.setZValue(10)
        self.proposal.setZValue(12)
        self.plot.getViewBox().fit_items = [self.observed, self.model]
        self.crosses = TargetCrosses(doc, channel, self.plot)
        self.marks = GestureMarks(self.plot)
        self.curves: ChannelCurves | None = None
        self.offsets: dict[int, float] = {}
        self.show_dominance = True
        self.show_rd = False
        self.rd.setVisible(False)

    def _fit_label(self) -> None:
        """The value axis's title, "LO (mm)", or "LO" where the plot is too low for it."""
        self.plot.getAxis("left").fit_title(f"{self.channel} (mm)", self.channel,
                                            self.plot.getViewBox().height())

    # -- drawing ------------------------------------------------------------------------
    def redraw(self, structure: bool = False, curves: ChannelCurves | None = None,
               labels_only: bool = False) -> None:
        """Recompute this channel's curves from the document (or draw ``curves``, computed
        with the other channels' by :func:`gui.curves.channels_curves`); ``structure`` also
        resets the segmentation, the overlays and the view range; ``labels_only``: only the
        labels changed since the last redraw (no value, bound or selection)."""
        doc = self.doc
        rec = doc.recording
        if rec is None:
            for item in (self.observed, self.model, self.proposal):
                item.setData([], [])
            for runs in self.runs.values():
                runs.set_data(np.zeros(0), np.zeros(0), (0.0, 1.0))
            self.bands.set_segments(np.zeros(0), np.zeros(0), [], np.zeros(0, bool))
            self.crosses.clear()
            return
        c = curves if curves is not None else channel_curves(
            doc.preset, rec, self.channel, selected=doc.phoneme, with_rd=self.show_rd)
        self.curves = c
        if structure:
            if c.observed is not None:
                self.observed.setData(c.times, c.observed)
            else:
                self.observed.setData([], [])
            self._draw_raw(rec)
        self.model.setData(c.times, c.model)
        # the value range holds still while a target or a boundary is dragged (the
        # boundary's release redraws, and refits what left the range)
        if not structure and not self.crosses.dragging and doc.previewing is None:
            self.plot.getViewBox().keep_in_view()
        view = self.plot.getViewBox().viewRange()[0]
        if self.show_dominance:
            self.runs["dominance"].set_data(c.dom_x, c.dom_y, view)
            self.runs["selected_dom"].set_data(c.sel_x, c.sel_y, view)
        if self.show_rd:
            self.runs["rd"].set_data(c.dom_x, c.rd_y, view)
        self.backdrop.set_rest(c.rest)
        self.crosses.place(c, same_values=labels_only)
        if structure:
            self._draw_structure(rec, c)
        if structure or doc.proposal_preset is not None:
            self.redraw_proposal()

    def _show_runs(self, x0: float, x1: float) -> None:
        self._show_dominance(x0, x1)
        for runs in self.runs.values():
            if runs.item.isVisible():  # a hidden curve is given its runs when it is shown
                runs.show(x0, x1)

    def _show_dominance(self, x0: float, x1: float) -> None:
        """Every phoneme's dominance curves, while their targets are far enough apart to be
        drawn (:data:`gui.targets.MIN_TARGET_SPACING_PX`): closer, the dotted curves of a
        zoomed-out recording are a tangle that no one reads, and cost a tenth of each frame.
        The selected phoneme's are always drawn."""
        c = self.curves
        dense = False
        if c is not None and len(c.t_i):
            t = np.asarray(c.t_i, dtype=float)
            n = int(np.count_nonzero((t >= x0) & (t <= x1)))
            dense = n * MIN_TARGET_SPACING_PX > self.plot.getViewBox().width()
        shown = self.show_dominance and not dense
        if shown and not self.dominance.isVisible():
            self.runs["dominance"].show(x0, x1)
        self.dominance.setVisible(shown)

    def _draw_structure(self, rec: Recording, c: ChannelCurves) -> None:
        self.bands.set_segments(*segment_arrays(rec), self._selected_mask(c))
        self.redraw_overlays()
        self.reset_view()

    def redraw_labels(self, curves: ChannelCurves | None = None,
                      segments: tuple[np.ndarray, np.ndarray, list[str]] | None = None,
                      ) -> None:
        """The curves (``curves``, or recomputed) and the segmentation again, after the
        labels were edited; ``segments``: the recording's :func:`gui.curves.segment_arrays`
        (each channel plot shows the same)."""
        self.redraw(curves=curves, labels_only=True)
        rec = self.doc.recording
        if rec is not None and self.curves is not None:
            self.bands.set_segments(*(segments or segment_arrays(rec)),
                                    self._selected_mask(self.curves))

    def redraw_overlays(self) -> None:
        doc = self.doc
        rec = doc.recording
        others = doc.shown_recordings()[1:]
        while len(self.overlay_items) < len(others):
            d = TimeCurve(OVERLAY_DATA_PEN)
            m = TimeCurve(OVERLAY_MODEL_PEN)
            for item in (d, m):
                item.setZValue(5)
                self.plot.addItem(item)
            self.overlay_items.append((d, m))
        for k, (d, m) in enumerate(self.overlay_items):
            if k >= len(others):
                d.setData([], [])
                m.setData([], [])
                continue
            other = doc.recordings[others[k]]
            if self.channel not in other.channels:
                d.setData([], [])
                m.setData([], [])
                continue
            off = align_offset(rec, other, doc.align_phone, doc.preset.label_map)
            oc = channel_curves(doc.preset, other, self.channel, offset=off, preset_only=True)
            d.setData(oc.times, oc.observed if oc.observed is not None else [])
            m.setData(oc.times, oc.model)

    def redraw_proposal(self) -> None:
        doc = self.doc
        rec = doc.recording
        if doc.proposal_preset is None or rec is None or self.curves is None:
            self.proposal.setData([], [])
            return
        pc = channel_curves(doc.proposal_preset, rec, self.channel, preset_only=True)
        if np.allclose(pc.model, self.curves.model, atol=1e-9):
            self.proposal.setData([], [])
        else:
            self.proposal.setData(pc.times, pc.model)

    def _draw_raw(self, rec: Recording) -> None:
        before = getattr(rec, "raw", None)  # the recording before the session's filter
        raw = before.channels.get(self.channel) if before is not None else None
        shown = self.show_raw and raw is not None
        if shown and self.raw is None:
            self.raw = TimeCurve(RAW_PEN)
            self.raw.setZValue(9)
            self.plot.addItem(self.raw)
        if self.raw is not None:
            self.raw.setData(rec.times, raw) if shown else self.raw.setData([], [])
            self.raw.setVisible(shown)

    def set_raw_shown(self, on: bool) -> None:
        """Draw the raw data, faint, under the filtered data (where the session filters)."""
        self.show_raw = on
        if self.doc.recording is not None:
            self._draw_raw(self.doc.recording)

    def _selected_mask(self, c: ChannelCurves) -> np.ndarray:
        return np.asarray([ph == self.doc.phoneme for ph in c.phonemes], dtype=bool)

    def update_selection(self) -> None:
        if self.curves is None:
            return
        mask = self._selected_mask(self.curves)
        self.bands.set_selected(mask)
        self.redraw()

    def reset_view(self) -> None:
        """The whole recording; the value range follows the data and the model shown."""
        rec = self.doc.recording
        vb = self.plot.getViewBox()
        vb.y_manual = False
        if rec is not None:
            vb.setXRange(float(rec.t0), float(rec.end), padding=0.01)
        vb.fit_y()

    def set_visibility(self, targets: bool, dominance: bool, rd: bool) -> None:
        self.show_dominance, self.show_rd = dominance, rd
        self._show_dominance(*self.plot.getViewBox().viewRange()[0])
        self.selected_dom.setVisible(dominance)
        self.rd.setVisible(rd)
        self.crosses.set_shown(targets)
        self.redraw()
