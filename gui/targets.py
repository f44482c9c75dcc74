"""The target crosses of one channel plot: one :class:`Target` per segment, in the scene only
near the view, red while their target lies outside its bounds, dragged to move the target.

The check of a target against its bounds is :func:`outside_bounds` (the value box's check,
:func:`core.bounds.outside_text`), used by the window and by the figure export alike.
"""

from __future__ import annotations

import numpy as np
import pyqtgraph as pg
from PySide6 import QtCore

from core.bounds import outside_text

from .curves import ChannelCurves, segments_of
from .document import Document
from .plot_items import EdgeMarkers, Target, target_pen

#: more segments than this in view: the target crosses are hidden until you zoom in
MAX_TARGETS_SHOWN = 150


def outside_bounds(doc: Document, phoneme: str, channel: str) -> str:
    """Why ``phoneme``'s target on ``channel`` (T, dt) lies outside its bounds, "" when
    inside: the value box's check (:func:`outside_text`)."""
    why = []
    for name in ("T", "dt"):
        b = doc.bound(phoneme, channel, name)
        why.append(outside_text(name, doc.value(phoneme, channel, name), b.lower, b.upper))
    return "\n".join(w for w in why if w)


class TargetCrosses(QtCore.QObject):
    """The crosses of ``channel``'s targets on ``plot``, and the triangles on its edges for
    the targets outside its value range."""

    #: (channel, segment index, T, dt) while a target is dragged
    dragged = QtCore.Signal(str, int, float, float)
    #: (channel, segment index) when a target drag ends
    released = QtCore.Signal(str, int)
    #: (channel, segment index) a target was pressed or clicked
    pressed = QtCore.Signal(str, int)

    def __init__(self, doc: Document, channel: str, plot: pg.PlotItem) -> None:
        super().__init__()
        self.doc = doc
        self.channel = channel
        self.plot = plot
        self.edges = EdgeMarkers()  # targets above or below the visible range
        plot.addItem(self.edges, ignoreBounds=True)
        plot.sigYRangeChanged.connect(lambda *_: self.mark_edges())
        plot.sigXRangeChanged.connect(lambda *_: self.sync())
        #: one cross per segment, in the scene only near the view (see :meth:`sync`)
        self.targets: list[Target] = []
        self.curves: ChannelCurves | None = None  # those last placed
        self.shown = True
        #: a target is being dragged (the value range holds still under the mouse)
        self.dragging = False
        self._n = 0
        self._outside: list[str] = []  # per cross: why its target is outside its bounds
        self._in_scene: set[int] = set()
        self._placed: tuple[np.ndarray, np.ndarray] | None = None
        self._updating = False
        doc.boundChanged.connect(self._on_bound_changed)

    def set_count(self, n: int) -> None:
        while len(self.targets) < n:
            t = Target(len(self.targets))
            t.describe = self.describe
            t.sigPositionChanged.connect(self._on_moved)
            t.sigPositionChangeFinished.connect(self._on_finished)
            t.sigPressed.connect(self._on_pressed)
            t.movable = not self.doc.locked
            self.targets.append(t)
        self._n = n
        self.sync()

    def set_shown(self, shown: bool) -> None:
        self.shown = shown
        self.sync()

    def sync(self) -> None:
        """Only the crosses in view are in the scene (with a margin of a tenth of the view
        each side, so a pan adds a few at a time), none while more than MAX_TARGETS_SHOWN are
        in view: every cross in the scene costs on every frame of a zoom or pan, shown or
        not."""
        c = self.curves
        n = self._n
        want: set[int] = set()
        if c is not None and n and self.shown:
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

    def place(self, c: ChannelCurves) -> None:
        """Move (and recolour) only the crosses whose target changed."""
        self.curves = c
        self._updating = True
        try:
            n = len(c.t_i)
            self.set_count(n)
            sel = self.doc.phoneme
            why = {ph: outside_bounds(self.doc, ph, self.channel) for ph in set(c.phonemes)}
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
            self.mark_edges()
        finally:
            self._updating = False

    def _on_bound_changed(self, phoneme: str, channel: str, name: str) -> None:
        if self.curves is not None and name in ("T", "dt"):
            self.place(self.curves)

    def mark_edges(self) -> None:
        if self._placed is None or not self.shown:
            self.edges.set_points(np.zeros(0), np.zeros(0), (0.0, 1.0))
            return
        self.edges.set_points(*self._placed, self.plot.getViewBox().viewRange()[1])

    def describe(self, k: int) -> str:
        """Cross ``k``'s tooltip: its phoneme, target and time, and why it is outside its
        bounds if it is."""
        c = self.curves
        if c is None or k >= len(c.t_i):
            return ""
        why = self._outside[k] if k < len(self._outside) else ""
        return (f"{c.phonemes[k]} on {self.channel}: T = {c.targets[k] - c.rest:+.2f} mm from "
                f"rest, at {c.t_i[k]:.3f} s.\nDrag to move the target (vertical: T, "
                f"horizontal: dt within the segment).") + (f"\n{why}" if why else "")

    def set_movable(self, movable: bool) -> None:
        for t in self.targets:
            t.movable = movable

    # -- dragging ---------------------------------------------------------------------------
    def segment_bounds(self, index: int) -> tuple[float, float]:
        seg = segments_of(self.doc.recording)[index]
        return float(seg.start), float(seg.end)

    def _on_moved(self, item: Target) -> None:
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
        self.dragged.emit(self.channel, item.index, T, dt)

    def _on_pressed(self, item: Target) -> None:
        self.dragging = True
        self.pressed.emit(self.channel, item.index)

    def _on_finished(self, item: Target) -> None:
        self.released.emit(self.channel, item.index)
        self.dragging = False
        self.plot.getViewBox().keep_in_view()
