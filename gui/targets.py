"""The target crosses of one channel plot: one per segment, all drawn by one
:class:`TargetCrossItem`, red while their target lies outside its bounds, dragged to move the
target (:class:`TargetCrosses` places them and turns a drag into the target's T and dt).

The check of a target against its bounds is :func:`outside_bounds` (the value box's check,
:func:`core.bounds.outside_text`), used by the window and by the figure export alike.
"""

from __future__ import annotations

from collections.abc import Callable

import numpy as np
import pyqtgraph as pg
from pyqtgraph.GraphicsScene.mouseEvents import HoverEvent, MouseClickEvent, MouseDragEvent
from PySide6 import QtCore, QtGui

from core.bounds import outside_text
from core.values import clamp_magnitude

from .curves import ChannelCurves, segments_of
from .document import Document
from .plot_items import (
    TARGET_HOVER_PEN,
    TARGET_OUT_PEN,
    TARGET_OUT_SEL_PEN,
    TARGET_PEN,
    TARGET_SEL_PEN,
    ViewSizedItem,
)

#: targets closer than this on average (px): the crosses are hidden until you zoom in. A cross
#: is 13 px wide and is taken only by a press on it: closer, they overlap into a blur that no
#: press can tell apart, and cost on every frame of a zoom (the densest frames of a zoom into a
#: long recording were those with the crosses 8 to 12 px apart)
MIN_TARGET_SPACING_PX = 12.0


#: the symbols' pixmaps, drawn once: by (what, size, device pixel ratio)
_SYMBOLS: dict[tuple[object, int, float], QtGui.QPixmap] = {}


def _symbol(key: object, full: int, ratio: float,
            draw: Callable[[QtGui.QPainter, float], None]) -> QtGui.QPixmap:
    """A ``full`` px square pixmap that ``draw(painter, centre)`` fills, antialiased, once
    per ``key`` and device pixel ratio."""
    pm = _SYMBOLS.get((key, full, ratio))
    if pm is None:
        pm = QtGui.QPixmap(int(full * ratio), int(full * ratio))
        pm.setDevicePixelRatio(ratio)
        pm.fill(QtCore.Qt.GlobalColor.transparent)
        q = QtGui.QPainter(pm)
        q.setRenderHint(QtGui.QPainter.RenderHint.Antialiasing)
        draw(q, full / 2)
        q.end()
        _SYMBOLS[(key, full, ratio)] = pm
    return pm


def _cross_pixmap(pen: QtGui.QPen, size: int, ratio: float) -> QtGui.QPixmap:
    """An antialiased 'x' of ``size`` px drawn once per pen and reused by every target."""
    def draw(q: QtGui.QPainter, c: float) -> None:
        round_pen = QtGui.QPen(pen)
        round_pen.setCapStyle(QtCore.Qt.PenCapStyle.RoundCap)
        q.setPen(round_pen)
        h = size / 2 * 0.72
        q.drawLine(QtCore.QPointF(c - h, c - h), QtCore.QPointF(c + h, c + h))
        q.drawLine(QtCore.QPointF(c - h, c + h), QtCore.QPointF(c + h, c - h))

    return _symbol(("x", pen.color().rgba(), pen.widthF()), size + int(pen.widthF() * 2) + 2,
                   ratio, draw)


def _triangle_pixmap(up: bool, size: int, ratio: float, colour: QtGui.QColor) -> QtGui.QPixmap:
    """A filled triangle in ``colour`` (the target's cross's: red outside its bounds),
    pointing up or down, drawn once."""
    def draw(q: QtGui.QPainter, c: float) -> None:
        q.setPen(QtGui.QPen(colour, 1))
        q.setBrush(colour)
        h = size / 2
        tip, base = (c - h, c + h * 0.75) if up else (c + h, c - h * 0.75)
        q.drawPolygon(QtGui.QPolygonF([QtCore.QPointF(c, tip), QtCore.QPointF(c - h, base),
                                       QtCore.QPointF(c + h, base)]))

    return _symbol(("up" if up else "down", size, colour.rgba()), size + 2, ratio, draw)


def target_pen(selected: bool, outside: bool) -> QtGui.QPen:
    """A cross's pen: red while its target lies outside its bounds (thicker when its phoneme
    is selected), else the selection's orange or the model's blue."""
    if outside:
        return TARGET_OUT_SEL_PEN if selected else TARGET_OUT_PEN
    return TARGET_SEL_PEN if selected else TARGET_PEN


class TargetCrossItem(ViewSizedItem):
    """Every target cross of one plot as one item: drawn in device pixels (they keep their
    size at any zoom) from a cached pixmap, dragged one at a time.

    One item for the lot: a plot has one cross per segment, and every item in the scene costs
    on every frame of a zoom or pan, in view or not. A cross is taken only by a press on it
    (on one of its strokes, the cross as drawn: :meth:`cross_at`) that the hover had
    highlighted first; any other press goes through to the plot, which pans: on a dense
    recording the crosses are a few pixels apart, and a press beside one is a pan.
    """

    #: a cross was pressed or clicked (its index)
    sigPressed = QtCore.Signal(int)
    #: a cross is dragged: (index, x, y) where the mouse puts it, in view coordinates
    sigDragged = QtCore.Signal(int, float, float)
    #: a drag ended (its index)
    sigFinished = QtCore.Signal(int)

    SIZE = 13  # px
    REACH = SIZE / 2  # px from a cross's centre (either way): its square
    STROKE_REACH = 2.5  # px from one of its strokes that are on it (the pen and a hand's slip)
    EDGE_SIZE = 11  # px: the triangle of a target above or below the value range
    EDGE_PAD = 7  # px from the plot's edge to the triangle's centre
    EDGE_TIP = "a target outside the shown range (Ctrl+wheel zooms the values)"

    def __init__(self) -> None:
        super().__init__()
        self.xs = np.zeros(0)
        self.ys = np.zeros(0)
        self.pens: list[QtGui.QPen] = []
        #: crosses (and edge triangles) are drawn while those in view are at least this many
        #: pixels of the plot's width apart on average (closer: none, until you zoom in)
        self.min_spacing_px: float | None = None
        self.describe: Callable[[int], str] | None = None  # index -> tooltip text
        self.movable = True
        self.moving: int | None = None  # the cross being dragged
        self._hover: int | None = None
        self._offset = QtCore.QPointF()
        self.setZValue(50)

    # -- contents ---------------------------------------------------------------------------
    def set_crosses(self, xs: np.ndarray, ys: np.ndarray, pens: list[QtGui.QPen]) -> None:
        if bool(len(xs)) != bool(len(self.xs)):
            self.prepareGeometryChange()  # the bounding rect appears or goes
        self.xs = np.asarray(xs, dtype=float).copy()
        self.ys = np.asarray(ys, dtype=float).copy()
        self.pens = list(pens)
        self.update()

    def set_position(self, k: int, x: float, y: float) -> None:
        self.xs[k], self.ys[k] = x, y
        self.update()

    def pos_of(self, k: int) -> QtCore.QPointF:
        """Where cross ``k`` is drawn (view coordinates)."""
        return QtCore.QPointF(float(self.xs[k]), float(self.ys[k]))

    def pen_of(self, k: int) -> QtGui.QPen:
        """The pen cross ``k`` is drawn with (hover aside)."""
        return self.pens[k]

    def _in_view(self) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """(the crosses drawn, the targets above the value range, those below), among those
        in the view's time span (cut ones at its sides included): none while they are closer
        than :attr:`min_spacing_px`. A target beyond the value range is its edge triangle;
        the cross being dragged is drawn wherever it is."""
        none = np.zeros(0, dtype=np.int64)
        vr, px, _ = self.view_scale()
        inside = none
        if vr is not None and self.isVisible() and len(self.xs):
            m_x = self.REACH * px
            inside = np.flatnonzero((self.xs >= vr.left() - m_x) & (self.xs <= vr.right() + m_x))
            if self.min_spacing_px is not None and px > 0 and \
                    inside.size * self.min_spacing_px > vr.width() / px:
                inside = none
        above = below = shown = inside
        if inside.size:
            if self.moving is not None:
                inside = inside[inside != self.moving]
            ys = self.ys[inside]
            above, below = inside[ys > vr.bottom()], inside[ys < vr.top()]
            shown = inside[(ys >= vr.top()) & (ys <= vr.bottom())]
        if self.moving is not None:
            shown = np.append(shown, self.moving)
        return shown, above, below

    def shown_indices(self) -> np.ndarray:
        """The crosses drawn: those in view (see :meth:`_in_view`)."""
        return self._in_view()[0]

    def off_range(self) -> tuple[np.ndarray, np.ndarray]:
        """(the crosses in the view's time span above its value range, those below): each
        drawn as a triangle on that edge, pointing to where it is."""
        return self._in_view()[1:]

    # -- drawing ----------------------------------------------------------------------------
    def boundingRect(self) -> QtCore.QRectF:  # noqa: N802 (Qt API)
        return super().boundingRect() if len(self.xs) else QtCore.QRectF()

    def paint(self, p: QtGui.QPainter, *args: object) -> None:
        ks, above, below = self._in_view()
        tr = p.transform()
        ratio = p.device().devicePixelRatioF() if p.device() is not None else 1.0
        xs = tr.m11() * self.xs[ks] + tr.m21() * self.ys[ks] + tr.m31()
        ys = tr.m12() * self.xs[ks] + tr.m22() * self.ys[ks] + tr.m32()
        pixmaps: dict[int, tuple[QtGui.QPixmap, float]] = {}  # per pen drawn
        p.save()
        p.resetTransform()
        for k, x, y in zip(ks.tolist(), xs.tolist(), ys.tolist(), strict=True):
            pen = TARGET_HOVER_PEN if k == self._hover else self.pens[k]
            got = pixmaps.get(id(pen))
            if got is None:
                pm = _cross_pixmap(pen, self.SIZE, ratio)
                got = pixmaps[id(pen)] = (pm, pm.width() / pm.devicePixelRatio() / 2)
            p.drawPixmap(QtCore.QPointF(x - got[1], y - got[1]), got[0])
        self._paint_edges(p, tr, ratio, above, below)
        p.restore()

    def _paint_edges(self, p: QtGui.QPainter, tr: QtGui.QTransform, ratio: float,
                     above: np.ndarray, below: np.ndarray) -> None:
        vr = self.view_scale()[0]
        if vr is None or not (above.size or below.size):
            return
        y_hi = tr.map(QtCore.QPointF(0, vr.bottom())).y()  # the top edge, in pixels
        y_lo = tr.map(QtCore.QPointF(0, vr.top())).y()
        for ks, up, y in ((above, True, y_hi + self.EDGE_PAD), (below, False,
                                                                 y_lo - self.EDGE_PAD)):
            xs = tr.m11() * self.xs[ks] + tr.m21() * self.ys[ks] + tr.m31()
            for k, x in zip(ks.tolist(), xs.tolist(), strict=True):
                pm = _triangle_pixmap(up, self.EDGE_SIZE, ratio, self.pens[k].color())
                h = pm.width() / pm.devicePixelRatio() / 2
                p.drawPixmap(QtCore.QPointF(x - h, y - h), pm)

    # -- the mouse --------------------------------------------------------------------------
    def cross_at(self, pos: QtCore.QPointF) -> int | None:
        """The drawn cross whose strokes ``pos`` (view coordinates) is on: within its square
        (:attr:`REACH` px of its centre either way) and :attr:`STROKE_REACH` px of one of its
        diagonals; of several, the nearest stroke."""
        ks = self.shown_indices()
        _, px, py = self.view_scale()
        if not ks.size or not px or not py:
            return None
        dx = np.abs(self.xs[ks] - pos.x()) / px
        dy = np.abs(self.ys[ks] - pos.y()) / py
        # on a stroke: within the cross's square and near one of its two diagonals (the gaps
        # between the arms are beside it, as is the space around it)
        stroke = np.abs(dx - dy) / np.sqrt(2.0)
        stroke[np.maximum(dx, dy) > self.REACH] = np.inf
        j = int(np.argmin(stroke))
        return int(ks[j]) if stroke[j] <= self.STROKE_REACH else None

    def mouseDragEvent(self, ev: MouseDragEvent) -> None:  # noqa: N802 (pyqtgraph API)
        if ev.button() != QtCore.Qt.MouseButton.LeftButton:
            return
        if ev.isStart():
            k = self.cross_at(ev.buttonDownPos())
            if k is None or k != self._hover:
                ev.ignore()  # the plot pans
                return
            self.sigPressed.emit(k)
            if not self.movable:
                return
            self._offset = self.pos_of(k) - ev.buttonDownPos()
            self.moving = k
        k = self.moving
        if k is None:
            return
        ev.accept()
        to = self._offset + ev.pos()
        self.sigDragged.emit(k, to.x(), to.y())
        if ev.isFinish():
            self.moving = None
            self.sigFinished.emit(k)

    def mouseClickEvent(self, ev: MouseClickEvent) -> None:  # noqa: N802 (pyqtgraph API)
        if ev.button() == QtCore.Qt.MouseButton.RightButton and self.moving is not None:
            ev.accept()  # a right click ends the drag where it is
            k, self.moving = self.moving, None
            self.sigFinished.emit(k)
            return
        if ev.button() != QtCore.Qt.MouseButton.LeftButton or self.moving is not None:
            return
        k = self.cross_at(ev.pos())
        if k is not None:
            ev.accept()
            self.sigPressed.emit(k)

    def hoverEvent(self, ev: HoverEvent) -> None:  # noqa: N802 (pyqtgraph API)
        """The cross under the pointer is highlighted (:data:`TARGET_HOVER_PEN`): the one a
        press there takes. With a button held (the press itself, a drag, even one whose
        first move leaves the plot) or once the pointer left the view, the highlight stays
        as it was: what a drag takes is what was highlighted before the press."""
        if not ev.acceptable:
            return  # a button is held, or the pointer left the view
        k = None if ev.isExit() else self.cross_at(ev.pos())
        hover = k if k is not None and self.movable and ev.acceptDrags(
            QtCore.Qt.MouseButton.LeftButton) else None
        if hover != self._hover:
            self._hover = hover
            self.update()
        if k is None and not ev.isExit():
            e = self.edge_at(ev.pos())
            if e is not None:
                text = self.describe(e).split("\n")[0] if self.describe is not None else ""
                self.setToolTip(f"{self.EDGE_TIP}\n{text}".strip())
                return
        self.setToolTip("" if k is None or self.describe is None else self.describe(k))

    def edge_at(self, pos: QtCore.QPointF) -> int | None:
        """The edge triangle under ``pos`` (view coordinates), by its target's index."""
        above, below = self.off_range()
        vr, px, py = self.view_scale()
        if vr is None or not px or not py:
            return None
        for ks, y in ((above, vr.bottom() - self.EDGE_PAD * py),
                      (below, vr.top() + self.EDGE_PAD * py)):
            if ks.size and abs(pos.y() - y) / py <= self.EDGE_SIZE / 2 + 2:
                d = np.abs(self.xs[ks] - pos.x()) / px
                j = int(np.argmin(d))
                if d[j] <= self.EDGE_SIZE / 2 + 2:
                    return int(ks[j])
        return None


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
        self._why: dict[str, str] = {}  # the same per phoneme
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

    def place(self, c: ChannelCurves, same_values: bool = False) -> None:
        """Put the crosses on ``c``'s targets, each in its pen; a cross being dragged stays
        under the mouse. ``same_values``: no value or bound changed since the last placing
        (only the labels did), so what it found outside its bounds still holds."""
        self.curves = c
        sel = self.doc.phoneme
        known = self._why if same_values else {}
        why = {ph: known[ph] if ph in known else outside_bounds(self.doc, ph, self.channel)
               for ph in set(c.phonemes)}
        self._why = why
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
