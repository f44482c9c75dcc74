"""The stack of plots on one time axis: the acoustic panes (:mod:`gui.acoustic`) over one
:class:`gui.channel_plot.ChannelPlot` per channel, the time cursor down all of them, the
title, the limits of zooms and pans, clicks and target drags turned into the document's
selection and undo steps. Only the plot of the channel that changed is redrawn.
"""

from __future__ import annotations

import numpy as np
import pyqtgraph as pg
from pyqtgraph.GraphicsScene.mouseEvents import MouseClickEvent
from PySide6 import QtCore, QtGui, QtWidgets

from .acoustic import AcousticPanes
from .channel_plot import ChannelPlot
from .commands import MoveTarget
from .cursor import CursorLine
from .curves import channels_curves, segment_arrays, segments_of
from .document import ALL, Document
from .lanes import ChannelLanes, SpeedLane, show_landmarks
from .plot_items import BACKGROUND
from .tier_editing import LabelEditor

TITLE_PT = 10.0
#: the least height (px) of a channel plot's data area: lower, its value ticks run into each
#: other and its title no longer fits; where the window has not the room for all the plots at
#: this height, the stack scrolls (:attr:`PlotStack.area`)
MIN_PLOT_PX = 80


class PlotStack(pg.GraphicsLayoutWidget):
    """One plot per channel, stacked, with a linked time axis, in a scroll area
    (:attr:`area`, what the window shows): where the plots cannot all be
    :data:`MIN_PLOT_PX` high, it scrolls them up and down."""

    #: (phoneme, channel) the user clicked in a band or on a target
    selectRequested = QtCore.Signal(str, str)
    #: what the gesture landmarks found and missed, in words (for the status line)
    landmarksChanged = QtCore.Signal(str)

    def __init__(self, doc: Document, parent: QtWidgets.QWidget | None = None) -> None:
        super().__init__(parent=parent)
        self.doc = doc
        self.setBackground(BACKGROUND)
        self.area = QtWidgets.QScrollArea()
        self.area.setWidgetResizable(True)  # the plots fill it, down to their least height
        self.area.setFrameShape(QtWidgets.QFrame.Shape.NoFrame)
        self.area.setHorizontalScrollBarPolicy(QtCore.Qt.ScrollBarPolicy.ScrollBarAlwaysOff)
        self.area.setWidget(self)
        self.plots: dict[str, ChannelPlot] = {}
        self.hidden: set[str] = set()
        self.show_targets = True
        self.show_dominance = True
        self.show_rd = False
        #: the optional lanes and overlays (View menu): raw data under the filtered, the
        #: velocity and acceleration lanes, the sensors' speed lanes, gesture landmarks
        self.show_raw = False
        self.lanes_shown: dict[str, bool] = {"v": False, "a": False, "speed": False}
        self.show_landmarks = False
        self.landmark_share = 0.2
        #: the phone last picked (a target pressed, a phone clicked): whose gesture is shown
        self.picked: int | None = None
        #: what the landmarks shown found and missed ("" when none are shown)
        self.landmarks_message = ""
        self.lanes: dict[str, ChannelLanes] = {}
        self.speed_lanes: list[SpeedLane] = []
        self._drag_old: tuple[str, str, float, float] | None = None
        #: the model's per-segment curves of the last label edit or preview, reused for
        #: the segments the next one leaves as they were (see gui.curves.channels_curves)
        self._label_cache: dict = {}
        #: the edits of the tier pane (:mod:`gui.tier_editing`)
        self.labels = LabelEditor(doc, self)
        doc.labelsChanged.connect(self._on_labels)
        self.scene().sigMouseClicked.connect(self._on_click)
        self.selectRequested.connect(lambda ph, ch: self.doc.select(ph, ch))
        doc.changed.connect(self.on_changed)
        doc.selectionChanged.connect(self.on_selection)
        doc.recordingsChanged.connect(self._on_recordings)
        doc.aboutToReset.connect(lambda: setattr(self, "_built_from", None))
        doc.proposalChanged.connect(self.on_proposal)
        doc.lockChanged.connect(self.on_lock)
        self.acoustic: AcousticPanes | None = None
        self.cursor: CursorLine | None = None
        self.show_acoustic = True
        self.setToolTip("")
        #: what the plots were built from (see :meth:`_structure`)
        self._built_from: list[object] | None = None
        #: what the title was last made from (see :meth:`_show_title`)
        self._title_key: tuple | None = None
        self.rebuild()

    def _structure(self) -> list[object]:
        """What the stack is built from: the recordings shown, in order (their signals,
        labels and audio, the objects themselves), how they are aligned, the channels. A
        role, a fit span or a speech rate changes none of it."""
        doc = self.doc
        out: list[object] = [doc.align_phone, tuple(doc.channels())]
        for i in doc.shown_recordings():
            r = doc.recordings[i]
            out += [r.path, r.t0, r.rate, r.phones, r.words, r.audio, *r.channels,
                    *r.channels.values()]
        return out

    def _on_recordings(self) -> None:
        """Rebuild the plots when what they are built from changed; else (a role, a fit
        span, a speech rate) the curves are redrawn by the document's ``changed``, in a
        fraction of the time (a rebuild takes about 0.2 s)."""
        def same(a: object, b: object) -> bool:  # arrays by identity, the rest by value
            return a is b or not isinstance(a, np.ndarray) and not isinstance(
                b, np.ndarray) and bool(a == b)

        now, was = self._structure(), self._built_from
        if was is None or len(was) != len(now) or not all(
                same(a, b) for a, b in zip(was, now, strict=True)):
            self.rebuild()

    def rebuild(self) -> None:
        """Recreate the plots for the document's channels (new recording or session)."""
        self._built_from = self._structure()
        if self.cursor is not None:
            self.cursor.remove()
            self.cursor = None
        self.ci.clear()
        for cp in self.plots.values():
            cp.deleteLater()
        self.plots = {}
        self.lanes, self.speed_lanes = {}, []
        self.picked = None
        chans = [c for c in self.doc.channels() if c not in self.hidden]
        rec = self.doc.recording
        self.acoustic = None
        top = 0
        if self.show_acoustic and rec is not None:
            self.acoustic = AcousticPanes(rec, self.doc.preset.label_map,
                                          tiers=self.labels.make_item())
            for k, p in enumerate(self.acoustic.plots):
                self.addItem(p, row=k, col=0)
            for edges in self.acoustic.edges:
                edges.set_segments(*segment_arrays(rec), np.zeros(0, bool))
            top = len(self.acoustic.plots)
        first: pg.PlotItem | None = None
        stacked: list[pg.PlotItem] = []
        kinds = [k for k in ("v", "a") if self.lanes_shown[k]]
        for ch in chans:
            cp = ChannelPlot(self.doc, ch)
            cp.bands.show_labels = self.acoustic is None  # else the tier pane shows them
            cp.set_visibility(self.show_targets, self.show_dominance, self.show_rd)
            cp.show_raw = self.show_raw
            stacked.append(cp.plot)
            if kinds and rec is not None and ch in rec.channels:
                self.lanes[ch] = ChannelLanes(self.doc, ch, kinds)
                stacked += list(self.lanes[ch].plots.values())
            cp.plot.getViewBox().timeZoomed.connect(self._fit_all)
            cp.crosses.pressed.connect(self._on_target_pressed)
            cp.crosses.dragged.connect(self._on_target_dragged)
            cp.crosses.released.connect(self._on_target_released)
            self.plots[ch] = cp
        if self.lanes_shown["speed"] and rec is not None:
            self.speed_lanes = [SpeedLane(self.doc, s) for s in rec.sensors]
            stacked += [lane.plot for lane in self.speed_lanes]
        for k, plot in enumerate(stacked):
            self.addItem(plot, row=top + k, col=0)
            if first is None:
                first = plot
            else:
                plot.setXLink(first)
            if k == len(stacked) - 1:  # one time axis, under the stack (the others cost
                plot.setLabel("bottom", "time (s)")  # every frame)
            else:
                plot.hideAxis("bottom")
        for cp in self.plots.values():
            cp.redraw(structure=True)
        for lanes in self.lanes.values():
            lanes.redraw(structure=True)
        for lane in self.speed_lanes:
            lane.redraw()
        self._update_landmarks()
        shown = stacked
        if self.acoustic is not None:
            if first is not None:
                self.acoustic.link(first)
            for p in self.acoustic.plots:
                p.getViewBox().timeZoomed.connect(self._fit_all)
            shown = self.acoustic.plots + shown
            self.acoustic.recompute()
        if shown:
            self.cursor = CursorLine(self.doc, shown)
        self._limit_time(shown)
        self._title_plot = shown[0] if shown and rec is not None else None
        self._show_title()
        for cp in self.plots.values():
            cp.plot.getViewBox().setMinimumHeight(MIN_PLOT_PX)
        self.updateGeometry()  # a new least height (minimumSizeHint) for the scroll area
        # emptied, the layout shrank to its minimum; only a resize of the view would give it
        # the view's size again
        self.ci.setGeometry(self.range)

    #: how far past the recordings shown a zoom or a pan may go (of their span)
    TIME_MARGIN = 0.05
    #: the narrowest view (s): a few audio periods
    MIN_SPAN_S = 0.002

    def _limit_time(self, shown: list[pg.PlotItem]) -> None:
        """Zooms and pans stay on the recordings shown (the current one and the overlays,
        as aligned), with a small margin: zoomed out without end, the crosses of a short
        recording pile into one tangle in a sea of nothing."""
        rec = self.doc.recording
        if rec is None or not shown:
            return
        lo, hi = float(rec.t0), float(rec.end)
        for cp in self.plots.values():
            for d, _ in cp.overlay_items:
                if d.xData is not None and len(d.xData):
                    lo, hi = min(lo, float(d.xData[0])), max(hi, float(d.xData[-1]))
        pad = self.TIME_MARGIN * max(hi - lo, self.MIN_SPAN_S)
        for p in shown:
            p.getViewBox().setLimits(xMin=lo - pad, xMax=hi + pad, minXRange=self.MIN_SPAN_S,
                                     maxXRange=hi - lo + 2 * pad)

    def minimumSizeHint(self) -> QtCore.QSize:  # noqa: N802 (Qt API)
        """As low as the panes and the plots can be (:data:`MIN_PLOT_PX`): the scroll area
        (:attr:`area`) scrolls a stack it cannot show whole at that height."""
        least = self.ci.effectiveSizeHint(QtCore.Qt.SizeHint.MinimumSize)
        return QtCore.QSize(super().minimumSizeHint().width(), int(np.ceil(least.height())))

    def resizeEvent(self, ev: QtGui.QResizeEvent) -> None:  # noqa: N802 (Qt API)
        if self._show_title():  # cut to the new width first: the old title's width would
            self.ci.layout.invalidate()  # hold the plots at the old one
        super().resizeEvent(ev)

    def _show_title(self) -> bool:
        """The title over the top plot, its words cut to the width of the plots (a long
        recording's words would otherwise widen every plot past the window); all of it in
        the tooltip. Whether its text changed."""
        plot = getattr(self, "_title_plot", None)
        if plot is None:
            return False
        name, words, over = self._title()
        key = (plot, name, words, over, self.viewport().width())
        if key == self._title_key:  # a boundary dragged: the same words
            return False
        self._title_key = key
        font = QtGui.QFont()
        font.setPointSizeF(TITLE_PT)
        fm = QtGui.QFontMetricsF(font)
        frame = f"{name} \u2014 \u201c\u201d{over}"
        room = self.viewport().width() - 100 - fm.horizontalAdvance(frame)
        shown = fm.elidedText(words, QtCore.Qt.TextElideMode.ElideRight, max(room, 40.0))
        extra = f" \u2014 \u201c{shown}\u201d" if words else ""
        text = f"{name}{extra}{over}"
        width = max(self.viewport().width() - 100.0, 40.0)
        if fm.horizontalAdvance(text) > width:  # a narrow view: the name is cut too
            text = fm.elidedText(text, QtCore.Qt.TextElideMode.ElideRight, width)
        if plot.titleLabel.text != text:
            plot.setTitle(text, size=f"{TITLE_PT:g}pt")
            full = f" \u2014 \u201c{words}\u201d" if words else ""
            plot.titleLabel.setToolTip(f"{name}{full}{over}")
            return True
        return False

    def on_lock(self, locked: bool) -> None:
        """No target can be dragged while a refinement runs on the values."""
        for cp in self.plots.values():
            cp.crosses.set_movable(not locked)

    def _title(self) -> tuple[str, str, str]:
        """(file name, the words said, how many recordings are overlaid) of the title."""
        rec = self.doc.recording
        if rec is None:
            return "", "", ""
        lm = self.doc.preset.label_map
        words = " ".join(w.label for w in rec.words if w.label.strip() and lm(w.label) != "#")
        n = len(self.doc.shown_recordings())
        over = f"  (+{n - 1} overlaid)" if n > 1 else ""
        return rec.path.name, words, over

    # -- document events ---------------------------------------------------------------
    def on_changed(self, phoneme: str, channel: str) -> None:
        self._label_cache.pop("params", None)  # see gui.curves.channels_curves
        if self._relabelled():
            return  # drawn on labelsChanged
        if channel == ALL:
            for cp in self.plots.values():
                cp.redraw()
                cp.redraw_overlays()
            for lanes in self.lanes.values():
                lanes.redraw()
        elif channel in self.plots:
            cp = self.plots[channel]
            cp.redraw()
            if len(self.doc.shown_recordings()) > 1:
                cp.redraw_overlays()
            if channel in self.lanes:
                self.lanes[channel].redraw()
        if self.show_landmarks:
            self._update_landmarks(None if channel == ALL else channel)

    def _relabelled(self) -> bool:
        """Whether the document is telling of the current recording's labels edit, which
        :meth:`_on_labels` has drawn already."""
        current = self.doc.relabelled
        return current is not None and current == self.doc.current

    def _on_labels(self, index: int) -> None:
        """The current recording's labels were edited (or an edit previewed): its tiers,
        the boundaries across the panes, the bands and every curve the model draws follow,
        with no rebuild."""
        if index != self.doc.current or self.doc.recording is None:
            return
        rec = self.doc.recording
        preview = self.doc.previewing is not None
        if not preview:  # the preset may have changed since the last preview
            self._label_cache.pop("params", None)
        segments = segment_arrays(rec)
        if self.acoustic is not None:
            self.acoustic.show_labels(rec, self.doc.preset.label_map)
            for edges in self.acoustic.edges:
                edges.set_segments(*segments, np.zeros(0, bool))
        curves = channels_curves(self.doc.preset, rec, list(self.plots),
                                 selected=self.doc.phoneme, with_rd=self.show_rd,
                                 cache=self._label_cache)
        overlays = len(self.doc.shown_recordings()) > 1  # aligned on the current's phones
        for ch, cp in self.plots.items():
            cp.redraw_labels(curves[ch], segments)
            if overlays:
                cp.redraw_overlays()
        for lanes in self.lanes.values():
            lanes.redraw()
        if self.show_landmarks:
            self._update_landmarks()
        self._built_from = self._structure()
        if not preview:  # a boundary moved: the same words (the release lays them out)
            self._show_title()

    def on_selection(self, phoneme: str, channel: str) -> None:
        if not self._relabelled():  # else drawn with this selection on labelsChanged
            for cp in self.plots.values():
                cp.update_selection()
        rec = self.doc.recording
        if self.picked is not None and (rec is None or self.picked >= len(rec.phones) or
                                        self.doc.preset.name_of(
                                            rec.phones[self.picked].label) != phoneme):
            self.picked = None  # another phoneme chosen (not by a pick): its own phone
        self._update_landmarks()

    # -- optional lanes, the raw data, gesture landmarks (View menu) ----------------------
    def set_lanes(self, **shown: bool) -> None:
        """Show or hide lanes: ``v`` (velocity), ``a`` (acceleration) under each channel,
        ``speed`` (each sensor's tangential velocity) under them all."""
        unknown = set(shown) - set(self.lanes_shown)
        if unknown:
            raise KeyError(f"no lane {sorted(unknown)[0]!r}")
        if any(self.lanes_shown[k] != on for k, on in shown.items()):
            self.lanes_shown.update(shown)
            self.rebuild()

    def set_raw(self, on: bool) -> None:
        """Draw the raw data (faint) under the filtered, where the session filters."""
        self.show_raw = on
        for cp in self.plots.values():
            cp.set_raw_shown(on)

    def set_landmarks(self, on: bool | None = None, share: float | None = None) -> None:
        """Show the gesture landmarks of the chosen phone, at ``share`` of peak velocity."""
        if on is not None:
            self.show_landmarks = on
        if share is not None:
            if not 0 < share < 1:
                raise ValueError(f"the share of peak velocity must be between 0 and 1, "
                                 f"not {share:g}")
            self.landmark_share = share
        self._update_landmarks()

    def _update_landmarks(self, channel: str | None = None) -> None:
        """Find and draw the landmarks on the selected channel's plot (when ``channel``,
        what changed, is it or None); :attr:`landmarks_message` and the status line are
        told what its data and model miss."""
        if channel is not None and channel != self.doc.channel:
            return
        self.landmarks_message = show_landmarks(self.doc, self.plots, self.lanes, self.picked,
                                                self.landmark_share, self.show_landmarks)
        if self.landmarks_message:
            self.landmarksChanged.emit(self.landmarks_message)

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

    def lane_plots(self) -> list[pg.PlotItem]:
        """The optional lanes shown (velocity, acceleration, sensor speed), top to bottom."""
        return [p for lanes in self.lanes.values() for p in lanes.plots.values()] + [
            lane.plot for lane in self.speed_lanes]

    def _fit_all(self, start: float, end: float) -> None:  # noqa: ARG002 (the signal's)
        """After an explicit zoom in one plot (the time link has moved them all) every plot
        fits its values to the new span."""
        for plot in [cp.plot for cp in self.plots.values()] + self.lane_plots():
            vb = plot.getViewBox()
            vb.y_manual = False
            vb.fit_y()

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
            self.picked = index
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
            if k is not None:
                self.picked = k
            if cp is not None and cp.curves is not None and k is not None \
                    and k < len(cp.curves.phonemes):
                self.selectRequested.emit(cp.curves.phonemes[k], ch)
            self._update_landmarks()
            return
