"""The target crosses of one channel plot: one per segment, all drawn by one
:class:`TargetCrossItem`, red while their target lies outside its bounds, dragged to move the
target.

The check of a target against its bounds is :func:`outside_bounds` (the value box's check,
:func:`core.bounds.outside_text`), used by the window and by the figure export alike.
"""

from __future__ import annotations

import numpy as np
import pyqtgraph as pg
from PySide6 import QtCore, QtGui

from core.bounds import outside_text
from core.preset import clamp_magnitude

from .curves import ChannelCurves, segments_of
from .document import Document
from .plot_items import TargetCrossItem, target_pen

#: targets closer than this on average (px): the crosses are hidden until you zoom in (more
#: would be a blur of overlapping crosses, and cost on every frame of a zoom)
MIN_TARGET_SPACING_PX = 8.0


def outside_bounds(doc: Document, phoneme: str, channel: str) -> str:
    """Why ``phoneme``'s target on ``channel`` (T, dt) lies outside its bounds, "" when
    inside: the value box's check (:func:`outside_text`)."""
    why = []
    for name in ("T", "dt"):
        b = doc.bound(phoneme, channel, name)
        why.append(outside_text(name, doc.value(phoneme, channel, name), b.lower, b.upper))
    return "\n".join(w for w in why if w)


class TargetCrosses(QtCore.QObject):
    """The crosses of ``channel``'s targets on ``plot`` (with the triangles on its edges for
    the targets outside its value range: :meth:`TargetCrossItem.off_range`)."""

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
        #: every cross of the plot, drawn where in view (see :class:`TargetCrossItem`)
        self.item = TargetCrossItem()
        self.item.min_spacing_px = MIN_TARGET_SPACING_PX
        self.item.describe = self.describe
        self.item.movable = not doc.locked
        self.item.sigDragged.connect(self._on_dragged)
        self.item.sigFinished.connect(self._on_finished)
        self.item.sigPressed.connect(self._on_pressed)
        plot.addItem(self.item, ignoreBounds=True)
        self.curves: ChannelCurves | None = None  # those last placed
        self.shown = True
        #: a target is being dragged (the value range holds still under the mouse)
        self.dragging = False
        self._outside: list[str] = []  # per cross: why its target is outside its bounds
        self._placed: tuple[np.ndarray, np.ndarray] | None = None
        self._styles: list[tuple[bool, bool]] = []
        doc.boundChanged.connect(self._on_bound_changed)

    @property
    def count(self) -> int:
        """The number of crosses (one per segment of the recording drawn)."""
        return len(self.item.xs)

    def pos(self, k: int) -> QtCore.QPointF:
        """Where cross ``k`` is (view coordinates: its target time and T + rest)."""
        return self.item.pos_of(k)

    def pen(self, k: int) -> QtGui.QPen:
        """The pen cross ``k`` is drawn with (:func:`target_pen` of its state)."""
        return self.item.pen_of(k)

    def clear(self) -> None:
        self.curves = None
        self._placed = None
        self.item.set_crosses(np.zeros(0), np.zeros(0), [])

    def set_shown(self, shown: bool) -> None:
        self.shown = shown
        self.item.setVisible(shown)

    def place(self, c: ChannelCurves) -> None:
        """Put the crosses on ``c``'s targets, each in its pen; a cross being dragged stays
        under the mouse."""
        self.curves = c
        sel = self.doc.phoneme
        why = {ph: outside_bounds(self.doc, ph, self.channel) for ph in set(c.phonemes)}
        self._outside = [why[ph] for ph in c.phonemes]
        styles = [(ph == sel, bool(why[ph])) for ph in c.phonemes]
        item = self.item
        xs, ys = np.asarray(c.t_i, dtype=float), np.asarray(c.targets, dtype=float)
        k = item.moving
        prev = self._placed
        if (prev is not None and styles == self._styles and np.array_equal(prev[0], xs)
                and np.array_equal(prev[1], ys)):
            return  # nothing moved: no repaint
        if k is not None and k < len(xs) and len(item.xs) == len(xs):
            xs, ys = xs.copy(), ys.copy()
            xs[k], ys[k] = item.xs[k], item.ys[k]
        item.set_crosses(xs, ys, [target_pen(*st) for st in styles])
        self._styles = styles
        self._placed = (np.asarray(c.t_i, dtype=float).copy(),
                        np.asarray(c.targets, dtype=float).copy())

    def _on_bound_changed(self, phoneme: str, channel: str, name: str) -> None:
        if self.curves is not None and name in ("T", "dt"):
            self.place(self.curves)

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
        self.item.movable = movable

    # -- dragging ---------------------------------------------------------------------------
    def segment_bounds(self, index: int) -> tuple[float, float]:
        seg = segments_of(self.doc.recording)[index]
        return float(seg.start), float(seg.end)

    def _on_dragged(self, k: int, x: float, y: float) -> None:
        """The mouse put cross ``k`` at (x, y): it stays within its segment in time."""
        if self.curves is None:
            return
        start, end = self.segment_bounds(k)
        x = min(max(x, start), end)
        # dragged past the plot's edge, the target stops at the largest value accepted
        T = clamp_magnitude("T", float(y - self.curves.rest))
        self.item.set_position(k, x, self.curves.rest + T)
        dt = float(x - 0.5 * (start + end))
        self.dragging = True
        self.dragged.emit(self.channel, k, T, dt)

    def _on_pressed(self, k: int) -> None:
        self.pressed.emit(self.channel, k)

    def _on_finished(self, k: int) -> None:
        self.released.emit(self.channel, k)
        self.dragging = False
        self.plot.getViewBox().keep_in_view()
