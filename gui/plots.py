"""Stacked channel plots with a linked time axis: data, model, dominances, targets, bands.

Each plot keeps one item per kind of curve and updates it with ``setData``: all the
dominance curves of a plot are one ``PlotDataItem`` with NaN separators (``connect="finite"``),
the segmentation is one :class:`SegmentBands` item, targets are :class:`Target` crosses. Only the
plot of the channel that changed is redrawn.
"""

from __future__ import annotations

import numpy as np
import pyqtgraph as pg
from pyqtgraph.GraphicsScene.mouseEvents import MouseClickEvent
from PySide6 import QtCore, QtWidgets

from core.bounds import outside_text
from core.params import CHANNELS
from core.recording import Recording

from .acoustic import AcousticPanes
from .commands import MoveTarget
from .cursor import CursorLines
from .curves import ChannelCurves, align_offset, channel_curves, segment_arrays, segments_of
from .document import ALL, Document
from .navigation import TimeViewBox
from .plot_items import (
    DATA_PEN,
    DOM_PEN,
    MODEL_PEN,
    OVERLAY_DATA_PEN,
    OVERLAY_MODEL_PEN,
    PROPOSAL_PEN,
    RD_PEN,
    REST_PEN,
    SEL_PEN,
    EdgeMarkers,
    SegmentBands,
    Target,
    clip_to_view,
    quiet_axes,
    target_pen,
)

#: more segments than this in view: the target crosses are hidden until you zoom in
MAX_TARGETS_SHOWN = 150


class ChannelPlot(QtCore.QObject):
    """One channel's plot of the current recording (and its overlays)."""

    #: (channel, segment index, T, dt) while a target is dragged
    targetDragged = QtCore.Signal(str, int, float, float)
    #: (channel, segment index) when a target drag ends
    targetReleased = QtCore.Signal(str, int)
    #: (channel, segment index) a target was pressed or clicked
    targetPressed = QtCore.Signal(str, int)

    def __init__(self, doc: Document, channel: str) -> None:
        super().__init__()
        self.doc = doc
        self.channel = channel
        self.plot = pg.PlotItem(viewBox=TimeViewBox())
        self.plot.setMenuEnabled(True)
        self.plot.showGrid(x=False, y=True, alpha=0.15)
        self.plot.setLabel("left", f"{channel} (mm)")
        self.plot.getAxis("left").setWidth(58)
        self.plot.getAxis("left").setToolTip(CHANNELS.get(channel, channel))
        self.plot.hideButtons()
        quiet_axes(self.plot)
        self.bands = SegmentBands()
        self.plot.addItem(self.bands, ignoreBounds=True)
        self.rest_line = pg.InfiniteLine(angle=0, pen=REST_PEN, movable=False)
        self.rest_line.setToolTip("rest value of the channel (targets are displacements "
                                  "from it)")
        self.plot.addItem(self.rest_line, ignoreBounds=True)
        self.dominance = pg.PlotDataItem(pen=DOM_PEN, connect="finite", antialias=False)
        self.rd = pg.PlotDataItem(pen=RD_PEN, connect="finite", antialias=False)
        self.selected_dom = pg.PlotDataItem(pen=SEL_PEN, connect="finite", antialias=False)
        self.observed = pg.PlotDataItem(pen=DATA_PEN, connect="finite", name="recorded")
        self.model = pg.PlotDataItem(pen=MODEL_PEN, name="model")
        self.proposal = pg.PlotDataItem(pen=PROPOSAL_PEN, name="proposal")
        for item in (self.dominance, self.rd, self.selected_dom):
            self.plot.addItem(item, ignoreBounds=True)  # the range follows data and model
            item.setZValue(1)
        self.overlay_items: list[tuple[pg.PlotDataItem, pg.PlotDataItem]] = []
        for item in (self.observed, self.model, self.proposal):
            self.plot.addItem(item)
            item.setZValue(10)
            clip_to_view(item)
        self.proposal.setZValue(12)
        # the recorded curve and the bands change only with the recording or the view: pixmaps
        cache = QtWidgets.QGraphicsItem.CacheMode.DeviceCoordinateCache
        self.observed.curve.setCacheMode(cache)
        self.bands.setCacheMode(cache)
        self.plot.getViewBox().fit_items = [self.observed, self.model]
        self._dragging = False
        self.edges = EdgeMarkers()  # targets above or below the visible range
        self.plot.addItem(self.edges, ignoreBounds=True)
        self.plot.sigYRangeChanged.connect(lambda *_: self._mark_edges())
        self.plot.sigXRangeChanged.connect(lambda *_: self._sync_targets())
        #: one cross per segment, in the scene only near the view (see _sync_targets)
        self.targets: list[Target] = []
        self._n_targets = 0
        self._outside: list[str] = []  # per cross: why its target is outside its bounds
        self._in_scene: set[int] = set()
        self.curves: ChannelCurves | None = None
        self.offsets: dict[int, float] = {}
        self._placed: tuple[np.ndarray, np.ndarray] | None = None
        self._updating = False
        self.show_targets = True
        self.show_dominance = True
        self.show_rd = False
        self.rd.setVisible(False)
        doc.boundChanged.connect(self._on_bound_changed)

    # -- drawing ------------------------------------------------------------------------
    def redraw(self, structure: bool = False) -> None:
        """Recompute this channel's curves from the document; ``structure`` also resets the
        segmentation, the overlays and the view range."""
        doc = self.doc
        rec = doc.recording
        self._updating = True
        try:
            if rec is None:
                for item in (self.observed, self.model, self.dominance, self.rd,
                             self.selected_dom, self.proposal):
                    item.setData([], [])
                self.bands.set_segments(np.zeros(0), np.zeros(0), [], np.zeros(0, bool))
                self._set_target_count(0)
                return
            c = channel_curves(doc.preset, rec, self.channel, selected=doc.phoneme,
                               with_rd=self.show_rd)
            self.curves = c
            if structure:
                if c.observed is not None:
                    self.observed.setData(c.times, c.observed)
                else:
                    self.observed.setData([], [])
            self.model.setData(c.times, c.model)
            if not structure and not self._dragging:
                self.plot.getViewBox().keep_in_view()
            if self.show_dominance:
                self.dominance.setData(c.dom_x, c.dom_y)
                self.selected_dom.setData(c.sel_x, c.sel_y)
            if self.show_rd:
                self.rd.setData(c.dom_x, c.rd_y)
            self.rest_line.setValue(c.rest)
            self._place_targets(c)
            if structure:
                self._draw_structure(rec, c)
            if structure or doc.proposal_preset is not None:
                self.redraw_proposal()
        finally:
            self._updating = False

    def _draw_structure(self, rec: Recording, c: ChannelCurves) -> None:
        self.bands.set_segments(*segment_arrays(rec), self._selected_mask(c))
        self.redraw_overlays()
        self.reset_view()

    def redraw_overlays(self) -> None:
        doc = self.doc
        rec = doc.recording
        others = doc.shown_recordings()[1:]
        while len(self.overlay_items) < len(others):
            d = pg.PlotDataItem(pen=OVERLAY_DATA_PEN, connect="finite")
            m = pg.PlotDataItem(pen=OVERLAY_MODEL_PEN)
            for item in (d, m):
                item.setZValue(5)
                self.plot.addItem(item)
                clip_to_view(item)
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

    def _selected_mask(self, c: ChannelCurves) -> np.ndarray:
        return np.asarray([ph == self.doc.phoneme for ph in c.phonemes], dtype=bool)

    def update_selection(self) -> None:
        if self.curves is None:
            return
        mask = self._selected_mask(self.curves)
        self.bands.set_selected(mask)
        self.redraw()

    def _set_target_count(self, n: int) -> None:
        while len(self.targets) < n:
            t = Target(len(self.targets))
            t.describe = self.describe_target
            t.sigPositionChanged.connect(self._on_target_moved)
            t.sigPositionChangeFinished.connect(self._on_target_finished)
            t.sigPressed.connect(self._on_target_pressed)
            t.movable = not self.doc.locked
            self.targets.append(t)
        self._n_targets = n
        self._sync_targets()

    def _sync_targets(self) -> None:
        """Only the crosses in view are in the scene (with a margin of a tenth of the view
        each side, so a pan adds a few at a time), none while more than MAX_TARGETS_SHOWN are
        in view: every cross in the scene costs on every frame of a zoom or pan, shown or
        not."""
        c = self.curves
        n = self._n_targets
        want: set[int] = set()
        if c is not None and n and self.show_targets:
            t_i = c.t_i[:n]
            (x0, x1), _ = self.plot.getViewBox().viewRange()
            crowded = int(np.count_nonzero((t_i >= x0) & (t_i <= x1))) > MAX_TARGETS_SHOWN
            if not crowded:
                m = 0.1 * (x1 - x0)
                want = set(np.nonzero((t_i >= x0 - m) & (t_i <= x1 + m))[0].tolist())
        want |= {k for k in self._in_scene if k < n and self.targets[k].moving}
        for k in self._in_scene - want:
            self.plot.removeItem(self.targets[k])
        for k in sorted(want - self._in_scene):
            self.plot.addItem(self.targets[k], ignoreBounds=True)
        self._in_scene = want

    def _place_targets(self, c: ChannelCurves) -> None:
        """Move (and recolour) only the crosses whose target changed."""
        n = len(c.t_i)
        self._set_target_count(n)
        sel = self.doc.phoneme
        why = {ph: self.outside_bounds(ph) for ph in set(c.phonemes)}
        self._outside = [why[ph] for ph in c.phonemes]
        prev = self._placed
        same = prev is not None and len(prev[0]) == n
        for k in range(n):
            t = self.targets[k]
            x, y = float(c.t_i[k]), float(c.targets[k])
            if not t.moving and not (same and prev[0][k] == x and prev[1][k] == y):
                t.setPos(x, y)
            style = (c.phonemes[k] == sel, bool(why[c.phonemes[k]]))
            if t.style != style:
                t.setPen(target_pen(*style))
                t.style = style
        self._placed = (c.t_i.copy(), c.targets.copy())
        self._mark_edges()

    def outside_bounds(self, phoneme: str) -> str:
        """Why ``phoneme``'s target on this channel (T, dt) lies outside its bounds, "" when
        inside: the value box's check (:func:`outside_text`)."""
        doc = self.doc
        why = []
        for name in ("T", "dt"):
            b = doc.bound(phoneme, self.channel, name)
            why.append(outside_text(name, doc.value(phoneme, self.channel, name),
                                    b.lower, b.upper))
        return "\n".join(w for w in why if w)

    def _on_bound_changed(self, phoneme: str, channel: str, name: str) -> None:
        if self.curves is not None and name in ("T", "dt"):
            self._place_targets(self.curves)

    def _mark_edges(self) -> None:
        if self._placed is None or not self.show_targets:
            self.edges.set_points(np.zeros(0), np.zeros(0), (0.0, 1.0))
            return
        self.edges.set_points(*self._placed, self.plot.getViewBox().viewRange()[1])

    def describe_target(self, k: int) -> str:
        c = self.curves
        if c is None or k >= len(c.t_i):
            return ""
        why = self._outside[k] if k < len(self._outside) else ""
        return (f"{c.phonemes[k]} on {self.channel}: T = {c.targets[k] - c.rest:+.2f} mm from "
                f"rest, at {c.t_i[k]:.3f} s.\nDrag to move the target (vertical: T, "
                f"horizontal: dt within the segment).") + (f"\n{why}" if why else "")

    def reset_view(self) -> None:
        """The whole recording; the value range follows the data and the model shown."""
        rec = self.doc.recording
        vb = self.plot.getViewBox()
        vb.y_manual = False
        if rec is not None:
            vb.setXRange(float(rec.t0), float(rec.end), padding=0.01)
        vb.fit_y()

    def set_visibility(self, targets: bool, dominance: bool, rd: bool) -> None:
        self.show_targets, self.show_dominance, self.show_rd = targets, dominance, rd
        self.dominance.setVisible(dominance)
        self.selected_dom.setVisible(dominance)
        self.rd.setVisible(rd)
        self._sync_targets()
        self.redraw()

    # -- target dragging ------------------------------------------------------------------
    def segment_bounds(self, index: int) -> tuple[float, float]:
        seg = segments_of(self.doc.recording)[index]
        return float(seg.start), float(seg.end)

    def _on_target_moved(self, item: Target) -> None:
        if self._updating or not item.moving or self.curves is None:
            return
        start, end = self.segment_bounds(item.index)
        pos = item.pos()
        x = min(max(pos.x(), start), end)
        if x != pos.x():
            self._updating = True
            try:
                item.setPos(x, pos.y())
            finally:
                self._updating = False
        T = float(pos.y() - self.curves.rest)
        dt = float(x - 0.5 * (start + end))
        self.targetDragged.emit(self.channel, item.index, T, dt)

    def _on_target_pressed(self, item: Target) -> None:
        self._dragging = True  # the value range holds still under the mouse
        self.targetPressed.emit(self.channel, item.index)

    def _on_target_finished(self, item: Target) -> None:
        self.targetReleased.emit(self.channel, item.index)
        self._dragging = False
        self.plot.getViewBox().keep_in_view()


class PlotStack(pg.GraphicsLayoutWidget):
    """One plot per channel, stacked, with a linked time axis."""

    #: (phoneme, channel) the user clicked in a band or on a target
    selectRequested = QtCore.Signal(str, str)

    def __init__(self, doc: Document, parent: QtWidgets.QWidget | None = None) -> None:
        super().__init__(parent=parent)
        self.doc = doc
        self.setBackground("w")
        self.plots: dict[str, ChannelPlot] = {}
        self.hidden: set[str] = set()
        self.show_targets = True
        self.show_dominance = True
        self.show_rd = False
        self._drag_old: tuple[str, str, float, float] | None = None
        self.scene().sigMouseClicked.connect(self._on_click)
        self.selectRequested.connect(lambda ph, ch: self.doc.select(ph, ch))
        doc.changed.connect(self.on_changed)
        doc.selectionChanged.connect(self.on_selection)
        doc.recordingsChanged.connect(self.rebuild)
        doc.proposalChanged.connect(self.on_proposal)
        doc.lockChanged.connect(self.on_lock)
        self.acoustic: AcousticPanes | None = None
        self.cursor: CursorLines | None = None
        self.show_acoustic = True
        self.setToolTip("")
        self.rebuild()

    def rebuild(self) -> None:
        """Recreate the plots for the document's channels (new recording or session)."""
        self.ci.clear()
        for cp in self.plots.values():
            cp.deleteLater()
        self.plots = {}
        chans = [c for c in self.doc.channels() if c not in self.hidden]
        rec = self.doc.recording
        self.acoustic = None
        top = 0
        if self.show_acoustic and rec is not None:
            self.acoustic = AcousticPanes(rec, self.doc.preset.label_map)
            for k, p in enumerate(self.acoustic.plots):
                self.addItem(p, row=k, col=0)
                if p is not self.acoustic.tier_plot:
                    edges = SegmentBands(edges_only=True)
                    edges.set_segments(*segment_arrays(rec), np.zeros(0, bool))
                    p.addItem(edges, ignoreBounds=True)
            top = len(self.acoustic.plots)
        first: pg.PlotItem | None = None
        for k, ch in enumerate(chans):
            cp = ChannelPlot(self.doc, ch)
            cp.set_visibility(self.show_targets, self.show_dominance, self.show_rd)
            self.addItem(cp.plot, row=top + k, col=0)
            if first is None:
                first = cp.plot
            else:
                cp.plot.setXLink(first)
            last = k == len(chans) - 1
            if last:  # one time axis, under the stack (the others cost every frame)
                cp.plot.setLabel("bottom", "time (s)")
            else:
                cp.plot.hideAxis("bottom")
            cp.targetPressed.connect(self._on_target_pressed)
            cp.targetDragged.connect(self._on_target_dragged)
            cp.targetReleased.connect(self._on_target_released)
            self.plots[ch] = cp
            cp.redraw(structure=True)
        shown = [cp.plot for cp in self.plots.values()]
        if self.acoustic is not None:
            if first is not None:
                self.acoustic.link(first)
            shown = self.acoustic.plots + shown
            self.acoustic.recompute()
        self.cursor = CursorLines(self.doc, shown)
        if shown and rec is not None:
            shown[0].setTitle(self._title(), size="10pt")

    def on_lock(self, locked: bool) -> None:
        """No target can be dragged while a refinement runs on the values."""
        for cp in self.plots.values():
            for t in cp.targets:
                t.movable = not locked

    def _title(self) -> str:
        rec = self.doc.recording
        if rec is None:
            return ""
        name = rec.path.name
        lm = self.doc.preset.label_map
        words = " ".join(w.label for w in rec.words if w.label.strip() and lm(w.label) != "#")
        extra = f" \u2014 \u201c{words}\u201d" if words else ""
        n = len(self.doc.shown_recordings())
        over = f"  (+{n - 1} overlaid)" if n > 1 else ""
        return f"{name}{extra}{over}"

    # -- document events ---------------------------------------------------------------
    def on_changed(self, phoneme: str, channel: str) -> None:
        if channel == ALL:
            for cp in self.plots.values():
                cp.redraw()
                cp.redraw_overlays()
        elif channel in self.plots:
            cp = self.plots[channel]
            cp.redraw()
            if len(self.doc.shown_recordings()) > 1:
                cp.redraw_overlays()

    def on_selection(self, phoneme: str, channel: str) -> None:
        for cp in self.plots.values():
            cp.update_selection()

    def on_proposal(self) -> None:
        for cp in self.plots.values():
            cp.redraw_proposal()

    def set_visibility(self, targets: bool | None = None, dominance: bool | None = None,
                       rd: bool | None = None) -> None:
        if targets is not None:
            self.show_targets = targets
        if dominance is not None:
            self.show_dominance = dominance
        if rd is not None:
            self.show_rd = rd
        for cp in self.plots.values():
            cp.set_visibility(self.show_targets, self.show_dominance, self.show_rd)

    def reset_views(self) -> None:
        for cp in self.plots.values():
            cp.reset_view()

    def visible_span(self) -> tuple[float, float]:
        """The time span shown (s)."""
        shown = [cp.plot for cp in self.plots.values()] or (
            self.acoustic.plots if self.acoustic is not None else [])
        x0, x1 = shown[0].getViewBox().viewRange()[0] if shown else (0.0, 0.0)
        return float(x0), float(x1)

    def zoom_to_segment(self, index: int) -> None:
        """Show phone ``index`` with its neighbours."""
        segs = segments_of(self.doc.recording)
        a, b = segs[max(index - 1, 0)].start, segs[min(index + 1, len(segs) - 1)].end
        for cp in self.plots.values():
            cp.plot.getViewBox().zoom_time(float(a), float(b))

    # -- target drags: live preview, one undo step on release ----------------------------
    def _on_target_dragged(self, channel: str, index: int, T: float, dt: float) -> None:
        if self.doc.locked:
            return
        ph = self.plots[channel].curves.phonemes[index]
        d = self.doc
        if self._drag_old is None:
            self._drag_old = (ph, channel, d.value(ph, channel, "T"), d.value(ph, channel, "dt"))
            d.select(ph, channel)
        d.apply_params(ph, channel, {"T": T, "dt": dt})

    def _on_target_released(self, channel: str, index: int) -> None:
        if self._drag_old is None:
            return
        ph, ch, T0, dt0 = self._drag_old
        self._drag_old = None
        d = self.doc
        new = (d.value(ph, ch, "T"), d.value(ph, ch, "dt"))
        if new != (T0, dt0):
            d.undo_stack.push(MoveTarget(d, ph, ch, (T0, dt0), new))

    # -- clicks -------------------------------------------------------------------------
    def _on_target_pressed(self, channel: str, index: int) -> None:
        cp = self.plots[channel]
        if cp.curves is not None and index < len(cp.curves.phonemes):
            self.selectRequested.emit(cp.curves.phonemes[index], channel)

    def _on_click(self, ev: MouseClickEvent) -> None:
        if ev.isAccepted() or ev.button() != QtCore.Qt.MouseButton.LeftButton:
            return
        first = next(iter(self.plots.values()), None)
        extra = [] if self.acoustic is None else [(None, p) for p in self.acoustic.plots]
        for ch, plot in extra + [(ch, cp.plot) for ch, cp in self.plots.items()]:
            vb = plot.getViewBox()
            if not vb.sceneBoundingRect().contains(ev.scenePos()):
                continue
            x = vb.mapSceneToView(ev.scenePos()).x()
            k = first.bands.segment_at(x) if first is not None else None
            if ev.double():
                if k is not None:
                    self.zoom_to_segment(k)
                return
            self.doc.set_cursor(x)
            cp = self.plots.get(ch) if ch is not None else None
            if cp is not None and cp.curves is not None and k is not None \
                    and k < len(cp.curves.phonemes):
                self.selectRequested.emit(cp.curves.phonemes[k], ch)
            return
