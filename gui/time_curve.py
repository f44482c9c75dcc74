"""A curve over time drawn with as little work per frame as a zoom or pan allows.

pyqtgraph's ``PlotDataItem`` redoes its clipping, downsampling and bounds on every change of
the view, in Python, for each curve of each linked plot. :class:`TimeCurve` instead builds
one path for the visible span widened by :data:`MARGIN` views on each side, at a
downsampling factor that is a power of two; a pan inside that window or a zoom that keeps
the factor redraws the same path. Its bounds are computed once per :meth:`TimeCurve.setData`.

A curve whose times are sorted (a channel, the waveform) is clipped to the window and
downsampled, keeping each chunk's minimum and maximum (its peaks). A curve of NaN-separated
runs (the dominances, whose runs overlap in time) is drawn whole, every k-th point of each
run (its ends kept) where a run has more points than pixels; its caller gives it only the
runs in view (:class:`InViewRuns`).
"""

from __future__ import annotations

import math

import numpy as np
import pyqtgraph as pg
from PySide6 import QtCore, QtGui

#: the path covers the view and this many view widths on either side
MARGIN = 0.1
#: a path built for a window this many times wider than the view is rebuilt (a zoom in)
SHRINK = 3.0
#: at most about this many points per pixel of the view's width are drawn
POINTS_PER_PX = 2.0
#: of runs (smooth, dotted): at most about this many points per pixel of their width
RUN_POINTS_PER_PX = 1.0


def covers(window: tuple[float, float], v0: float, v1: float) -> bool:
    """Whether what was drawn for ``window`` still serves the view v0..v1: the window holds
    the view and is at most :data:`SHRINK` times wider (else a zoom in draws too much)."""
    lo, hi = window
    return lo <= v0 and v1 <= hi and min(hi, 1e300) - max(lo, -1e300) <= SHRINK * (v1 - v0)


def runs_of(x: np.ndarray) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """The NaN-separated runs of ``x``: per point its run (a gap: the run before it), and per
    run the index of its first and of its last point."""
    finite = np.isfinite(x)
    starts = finite & ~np.concatenate([[False], finite[:-1]])
    run = np.maximum(np.cumsum(starts) - 1, 0)
    last = np.flatnonzero(finite & ~np.concatenate([finite[1:], [False]]))
    return run, np.flatnonzero(starts), last


def _peaks(x: np.ndarray, y: np.ndarray, ds: int) -> tuple[np.ndarray, np.ndarray]:
    """Each chunk of ``ds`` points as two: its minimum and its maximum, at its first time
    (a chunk holding a gap becomes a gap)."""
    n = (len(x) // ds) * ds
    if n < 2 * ds:
        return x, y
    chunks = y[:n].reshape(-1, ds)
    xs = np.repeat(x[:n:ds], 2)
    ys = np.empty(xs.size)
    ys[0::2] = chunks.min(axis=1)
    ys[1::2] = chunks.max(axis=1)
    if n < len(x):  # the tail, as it is
        xs, ys = np.concatenate([xs, x[n:]]), np.concatenate([ys, y[n:]])
    return xs, ys


def strokes(pen: QtGui.QPen) -> tuple[QtGui.QPen, list[float]]:
    """A pen wider than one pixel as a one-pixel pen drawn at a few downward offsets (device
    pixels).

    Qt's raster engine strokes a wider pen, antialiased, through its general stroker: about a
    hundred times the cost of its one-pixel line, which made the curves of a zoomed-out plot
    most of each frame. A second stroke ``width - 1`` (at most 0.9 px) lower makes the line
    about ``width`` px thick where it runs level and thinner where it is steep, as a broad
    nib writes.
    """
    thin = QtGui.QPen(pen)
    thin.setCosmetic(True)
    w = pen.widthF()
    if w <= 1.0:
        return thin, [0.0]
    thin.setWidthF(1.0)
    if pen.style() != QtCore.Qt.PenStyle.SolidLine:  # dashes are in widths: keep their length
        thin.setDashPattern([d * w for d in pen.dashPattern()])
        thin.setDashOffset(pen.dashOffset() * w)
    return thin, [0.0, min(w - 1.0, 0.9)]


class TimeCurve(pg.GraphicsObject):
    """A polyline of ``(x, y)`` (NaN gaps break it) in a plot's view coordinates."""

    def __init__(self, pen: QtGui.QPen, antialias: bool = True) -> None:
        super().__init__()
        self.pen = QtGui.QPen(pen)
        self.pen.setCosmetic(True)
        self._thin, self._offsets = strokes(self.pen)
        self.antialias = antialias
        self.xData: np.ndarray | None = None
        self.yData: np.ndarray | None = None
        self._sorted = True
        #: runs: each point's place in its run (-1: a gap), whether it ends its run, and the
        #: runs' summed duration
        self._run_pos = np.zeros(0, dtype=np.int64)
        self._run_end = np.zeros(0, dtype=bool)
        self._run_time = 0.0
        self._run_points = 0
        self._bounds: tuple[float, float, float, float] | None = None  # x0, x1, y0, y1
        self._rect: QtCore.QRectF | None = None
        self._rect_px = (0.0, 0.0)  # the pixel size (view units) the rect was padded for
        #: (window start, window end, factor) of the cached path, and the path
        self._window: tuple[float, float, int] | None = None
        self._path: QtGui.QPainterPath | None = None
        self.setFlag(self.GraphicsItemFlag.ItemHasNoContents, True)  # until it has data

    # -- data -------------------------------------------------------------------------------
    def setData(self, x: np.ndarray | list, y: np.ndarray | list) -> None:  # noqa: N802 (pyqtgraph's name)
        """New points: ``x`` sorted times, or NaN-separated runs in any order."""
        self.prepareGeometryChange()
        x = np.asarray(x, dtype=float)
        y = np.asarray(y, dtype=float)
        if x.shape != y.shape:
            raise ValueError(f"x and y differ in length ({x.size} and {y.size})")
        self.xData, self.yData = x, y
        self._window, self._path, self._rect = None, None, None
        fx, fy = np.isfinite(x), np.isfinite(y)
        if not fx.any() or not fy.any():
            self._bounds = None
        else:
            self._bounds = (float(x[fx].min()), float(x[fx].max()),
                            float(y[fy].min()), float(y[fy].max()))
        # nothing to draw: the scene skips the item (an empty proposal, overlay, ...)
        self.setFlag(self.GraphicsItemFlag.ItemHasNoContents, self._bounds is None)
        self._sorted = bool(fx.all()) and bool(np.all(x[1:] >= x[:-1]))
        if not self._sorted:
            self._index_runs(fx)
        self.update()

    def _index_runs(self, finite: np.ndarray) -> None:
        x = self.xData
        run, first, last = runs_of(x)
        self._run_pos = np.where(finite, np.arange(x.size) - first[run], -1) if first.size \
            else np.full(x.size, -1, dtype=np.int64)
        self._run_end = np.zeros(x.size, dtype=bool)
        self._run_end[last] = True
        self._run_time = float(np.sum(np.abs(x[last] - x[first])))
        self._run_points = int(np.count_nonzero(finite))

    def getData(self) -> tuple[np.ndarray | None, np.ndarray | None]:  # noqa: N802 (pyqtgraph's name)
        return self.xData, self.yData

    def setPen(self, pen: QtGui.QPen) -> None:  # noqa: N802 (Qt's name)
        self.prepareGeometryChange()
        self.pen = QtGui.QPen(pen)
        self.pen.setCosmetic(True)
        self._thin, self._offsets = strokes(self.pen)
        self._rect = None
        self.update()

    # -- geometry ---------------------------------------------------------------------------
    def _pixel_size(self) -> tuple[float, float]:
        vb = self.getViewBox()
        if vb is None:
            return 0.0, 0.0
        (x0, x1), (y0, y1) = vb.viewRange()
        w, h = vb.width(), vb.height()
        return (abs(x1 - x0) / w if w > 0 else 0.0), (abs(y1 - y0) / h if h > 0 else 0.0)

    def boundingRect(self) -> QtCore.QRectF:  # noqa: N802 (Qt API)
        if self._rect is None:
            if self._bounds is None:
                self._rect = QtCore.QRectF()
            else:
                x0, x1, y0, y1 = self._bounds
                px, py = self._rect_px = self._pixel_size()
                pad = self.pen.widthF() + 1.0  # px: the stroke's half width and its antialiasing
                self._rect = QtCore.QRectF(x0 - pad * px, y0 - pad * py,
                                           x1 - x0 + 2 * pad * px, y1 - y0 + 2 * pad * py)
        return self._rect

    def viewTransformChanged(self) -> None:  # noqa: N802 (pyqtgraph API)
        # the padding is in pixels: a new scale changes the rect in view coordinates (a pan
        # does not)
        super().viewTransformChanged()
        if self._rect is not None and self._pixel_size() != self._rect_px:
            self.prepareGeometryChange()
            self._rect = None

    def dataBounds(self, ax: int, frac: float = 1.0,  # noqa: N802 (pyqtgraph API)
                   orthoRange: tuple[float, float] | None = None,  # noqa: N803
                   ) -> tuple[float | None, float | None]:
        """The data's extent on axis ``ax`` (for the view box's "View All")."""
        if self._bounds is None:
            return None, None
        return self._bounds[0:2] if ax == 0 else self._bounds[2:4]

    # -- drawing ----------------------------------------------------------------------------
    def _factor(self, x0: float, x1: float, width: float) -> int:
        """The downsampling factor for the view x0..x1: a power of two (so that a zoom
        changes it rarely), at least 4 (a chunk becomes two points), or 1."""
        x = self.xData
        i0, i1 = np.searchsorted(x, (x0, x1))
        ratio = 2.0 * (i1 - i0) / (POINTS_PER_PX * max(width, 1.0))
        return 1 if ratio <= 2.0 else 1 << math.ceil(math.log2(ratio))

    def path(self) -> QtGui.QPainterPath | None:
        """The path drawn for the current view (cached while it covers the view)."""
        x, y = self.xData, self.yData
        if x is None or y is None or not len(x):
            return None
        vb = self.getViewBox()
        if vb is None:
            return None
        (v0, v1), _ = vb.viewRange()
        if not self._sorted:
            return self._runs_path(v0, v1, vb.width())
        ds = self._factor(v0, v1, vb.width())
        w = self._window
        if self._path is not None and w is not None and w[2] == ds and covers(
                (max(w[0], x[0]), min(w[1], x[-1])), max(v0, x[0]), min(v1, x[-1])):
            return self._path
        m = MARGIN * (v1 - v0)
        i0, i1 = np.searchsorted(x, (v0 - m, v1 + m))
        # chunks start at multiples of ds: a new window keeps the same peaks (no jitter)
        i0, i1 = (max(int(i0) - 1, 0) // ds) * ds, min(int(i1) + 1, len(x))
        lo = -np.inf if i0 == 0 else float(x[i0])
        hi = np.inf if i1 == len(x) else float(x[i1 - 1])
        xs, ys = x[i0:i1], y[i0:i1]
        if ds > 1:
            xs, ys = _peaks(xs, ys, ds)
        gaps = not np.isfinite(ys).all()
        self._path = pg.arrayToQPath(xs, ys, connect="finite" if gaps else "all")
        self._window = (lo, hi, ds)
        return self._path

    def _runs_path(self, v0: float, v1: float, width: float) -> QtGui.QPainterPath:
        """The runs, every ``ds``-th point of each (and its last) where the runs have more
        than :data:`RUN_POINTS_PER_PX` points per pixel of their width."""
        pixels = self._run_time * max(width, 1.0) / max(v1 - v0, 1e-12)
        ratio = self._run_points / max(pixels, 1.0) / RUN_POINTS_PER_PX
        ds = 1 if not ratio >= 2.0 or not math.isfinite(ratio) else 1 << int(
            math.floor(math.log2(ratio)))
        if self._path is None or self._window is None or self._window[2] != ds:
            x, y = self.xData, self.yData
            if ds > 1:
                keep = (self._run_pos % ds == 0) | self._run_end | (self._run_pos < 0)
                x, y = x[keep], y[keep]
            self._path = pg.arrayToQPath(x, y, connect="finite")
            self._window = (-np.inf, np.inf, ds)
        return self._path

    def paint(self, p: QtGui.QPainter, *args: object) -> None:
        path = self.path()
        if path is None:
            return
        p.setRenderHint(QtGui.QPainter.RenderHint.Antialiasing, self.antialias)
        p.setPen(self._thin)
        base = p.transform()
        # drawn as its peaks (more points than pixels), the curve's minimum-to-maximum strokes
        # give it its body: the second, lower stroke would double the work for a line weight
        # lost among them
        offsets = self._offsets if self._window is None or self._window[2] == 1 \
            else self._offsets[:1]
        for dy in offsets:
            if dy:
                p.setTransform(base * QtGui.QTransform.fromTranslate(0.0, dy))
            p.drawPath(path)
        p.setTransform(base)


class InViewRuns:
    """A NaN-separated curve of runs (one run per segment: the dominances), given to its item
    only for the runs that reach into a window around the view: the runs of a long recording
    outside the view would otherwise be stroked, dotted, on every frame of a pan. The window
    is kept while it covers the view (:func:`gui.time_curve.covers`), so that a pan or a zoom
    does not hand the item new runs on every frame."""

    MARGIN = 0.5  # of the view's width, on each side

    def __init__(self, item: TimeCurve) -> None:
        self.item = item
        self.x = np.zeros(0)
        self.y = np.zeros(0)
        self._run = np.zeros(0, dtype=np.int64)  # per point: its run (a gap: the run before)
        self._lo = np.zeros(0)  # per run: its time span
        self._hi = np.zeros(0)
        self._shown: np.ndarray | None = None  # the runs given to the item
        self.window: tuple[float, float] | None = None  # the span they were chosen for

    def set_data(self, x: np.ndarray, y: np.ndarray, view: tuple[float, float]) -> None:
        x, y = np.asarray(x, dtype=float), np.asarray(y, dtype=float)
        # compared bit for bit (the gaps are the same NaN): a tenth of the time of
        # np.array_equal(..., equal_nan=True), called for every dominance curve of every
        # plot on every move of a boundary's drag; a -0.0 for a 0.0 only draws them again
        if x.shape == self.x.shape and y.shape == self.y.shape and \
                x.tobytes() == self.x.tobytes() and y.tobytes() == self.y.tobytes():
            self.show(*view)  # the same runs (a boundary moved far from them): kept drawn
            return
        self.x, self.y = x, y
        self._run, first, _ = runs_of(self.x)
        finite = np.isfinite(self.x)
        # a run's points are consecutive: its span is a reduction from its first point to
        # the next run's (the gaps between count for nothing)
        if first.size:
            self._lo = np.minimum.reduceat(np.where(finite, self.x, np.inf), first)
            self._hi = np.maximum.reduceat(np.where(finite, self.x, -np.inf), first)
        else:
            self._lo, self._hi = np.zeros(0), np.zeros(0)
        self._shown = None
        self.window = None
        self.show(*view)

    def show(self, x0: float, x1: float) -> None:
        """Give the item the runs that reach into x0..x1 and its margins (unless those given
        still cover the view)."""
        if self.window is not None and covers(self.window, x0, x1):
            return
        m = self.MARGIN * (x1 - x0)
        self.window = (x0 - m, x1 + m)
        shown = (self._hi >= x0 - m) & (self._lo <= x1 + m)
        if self._shown is not None and np.array_equal(shown, self._shown):
            return
        self._shown = shown
        if shown.all():
            self.item.setData(self.x, self.y)
        else:
            keep = shown[self._run]
            self.item.setData(self.x[keep], self.y[keep])
