"""What a plot draws under its curves, as one item: :class:`PlotBackdrop` (the phone
segmentation, :class:`SegmentBands`; the grid; the rest line; the value axis's edge)."""

from __future__ import annotations

from collections.abc import Callable

import numpy as np
import pyqtgraph as pg
from pyqtgraph.GraphicsScene.mouseEvents import HoverEvent
from PySide6 import QtCore, QtGui

from .axes import ValueAxis
from .curves import visible_slice
from .plot_items import (
    BACKGROUND,
    BAND_B,
    BAND_EDGE,
    BAND_SEL,
    LABEL_COLOUR,
    LABEL_SEL_COLOUR,
    REST_PEN,
    ViewSizedItem,
    line_pairs,
    static_text,
)

#: band images by (segmentation, selection, kind, time scale, columns, rows): the channel
#: plots show the same bands at the same height, so one image serves them all (see
#: SegmentBands._image)
_BAND_IMAGES: dict[tuple, tuple[QtGui.QImage, np.ndarray]] = {}
#: their rows of pixels, by the same key but the rows: panes of other heights share them
_BAND_ROWS: dict[tuple, np.ndarray] = {}
#: a band image is its row repeated down the plot up to this many pixels (more: the row,
#: stretched when drawn); the images kept hold at most 4 times as many (16 MB)
FULL_IMAGE_PX = 1 << 20


def _premultiplied(colour: QtGui.QColor) -> int:
    """``colour`` as a premultiplied ARGB32 pixel."""
    a = colour.alpha()
    r, g, b = (round(v * a / 255) for v in (colour.red(), colour.green(), colour.blue()))
    return (a << 24) | (r << 16) | (g << 8) | b


def _over(top: int | np.ndarray, under: int | np.ndarray) -> np.ndarray:
    """Premultiplied ARGB32 pixels ``top`` composited over the pixels ``under`` (either may
    be one pixel)."""
    top, under = np.asarray(top, dtype=np.uint32), np.asarray(under, dtype=np.uint32)
    keep = 255 - (top >> 24)
    out = np.zeros(np.broadcast(top, under).shape, dtype=np.uint32)
    for shift in (24, 16, 8, 0):
        ch = (under >> shift) & 0xFF
        out |= ((((top >> shift) & 0xFF) + ch * keep // 255) & 0xFF) << shift
    return out


class PlotBackdrop(ViewSizedItem):
    """Everything of a plot that is neither a curve nor a target, as one item: the phone
    segmentation (:attr:`bands`, None for none), horizontal grid lines at the value axis's
    ticks as pyqtgraph's axis grid draws them (fainter for finer ticks; ``lines=False`` for
    none), the channel's rest value as a dashed line, and the value axis's line and tick
    marks at the plot's left edge (see :class:`ValueAxis`).

    One item, not the axis's grid and an item per kind: an axis with a grid spans the whole
    plot, so every frame of a pan repainted the axis, its tick labels included; and every
    item of every linked plot costs on every frame of a zoom or a pan.
    """

    ALPHA = 0.15
    TICK_PX = (5.0, 3.0)  # the tick marks' length per level, as pyqtgraph's axis draws them
    REST_TIP = "rest value of the channel (targets are displacements from it)"
    REST_REACH_PX = 3.0

    def __init__(self, axis: ValueAxis, lines: bool = True, bands: bool = True,
                 edges_only: bool = False) -> None:
        super().__init__()
        self.axis = axis
        self.lines = lines
        self.bands = SegmentBands(edges_only, on_change=self.update) if bands else None
        #: the rest value (a dashed line), None for none
        self.rest: float | None = None
        self._key: tuple[float, float, float] | None = None
        self._lines: list[tuple[QtGui.QPen, np.ndarray]] = []
        self._drawn_key: tuple | None = None
        self._drawn: list[tuple[QtGui.QPen, QtGui.QPainterPath]] = []
        self.setZValue(-100 if lines else 50)  # over a pane's image

    def _levels(self, y0: float, y1: float, height: float) -> list[tuple[QtGui.QPen, np.ndarray]]:
        key = (y0, y1, height, self.axis._tickLevels)  # fixed ticks by value, not by id
        if key != self._key:
            self._key = key
            self._lines = []
            if height <= 0 or not y1 > y0:
                return self._lines
            for i, ticks in enumerate(self.axis.tick_levels(y0, y1, height)):
                alpha = 255 / (i + 1) * self.ALPHA * min(max(0.05 * height / (len(ticks) + 1),
                                                             0.0), 1.0)
                colour = pg.mkColor(pg.getConfigOption("foreground"))
                colour.setAlpha(int(alpha))
                pen = QtGui.QPen(colour)
                pen.setCosmetic(True)
                self._lines.append((pen, ticks[(ticks >= y0) & (ticks <= y1)]))
        return self._lines

    def paint(self, p: QtGui.QPainter, *args: object) -> None:
        vb = self.getViewBox()
        if vb is None:
            return
        (x0, x1), (y0, y1) = vb.viewRange()
        if self.bands is not None:
            self.bands.draw(p, self.boundingRect())
        tr = p.transform()
        a, b = sorted((tr.m11() * x0 + tr.m31(), tr.m11() * x1 + tr.m31()))
        levels = self._levels(min(y0, y1), max(y0, y1), vb.height())
        # the lines are horizontal: in pixels, a time zoom or pan leaves them where they are
        # (to a rounding error)
        top, bottom = (tr.m22() * y + tr.m32() for y in (y0, y1))
        key = tuple(round(v, 3) for v in (a, b, top, bottom)) + (self._key, self.rest)
        if key != self._drawn_key:
            self._drawn_key, self._drawn = key, self._line_paths(tr, a, b, y0, y1, levels)
        p.save()
        p.resetTransform()
        p.setRenderHint(QtGui.QPainter.RenderHint.Antialiasing, False)
        for pen, path in self._drawn:
            p.setPen(pen)
            p.drawPath(path)
        p.restore()

    def _line_paths(self, tr: QtGui.QTransform, a: float, b: float, y0: float, y1: float,
                    levels: list[tuple[QtGui.QPen, np.ndarray]],
                    ) -> list[tuple[QtGui.QPen, QtGui.QPainterPath]]:
        """What :meth:`paint` draws over the bands, in device pixels, as (pen, path): the
        grid lines (one path per level, one call for all its lines), the rest line, the
        axis's edge and its tick marks."""
        out = []
        if self.lines:
            for pen, ticks in levels:
                ys = tr.m22() * ticks + tr.m32()
                out.append((pen, line_pairs(a, ys, b, ys)))
        if self.rest is not None and min(y0, y1) <= self.rest <= max(y0, y1):
            y = tr.m22() * self.rest + tr.m32()
            out.append((REST_PEN, line_pairs(a, y, b, y)))
        # the axis's line and its tick marks, pointing into the plot
        edge = self.axis.pen()
        edge.setCosmetic(True)
        top, bottom = sorted((tr.m22() * y0 + tr.m32(), tr.m22() * y1 + tr.m32()))
        ys = np.concatenate([tr.m22() * ticks + tr.m32() for _, ticks in levels[:2]]
                            + [np.zeros(0)])
        lengths = np.concatenate([np.full(len(ticks), length) for (_, ticks), length
                                  in zip(levels, self.TICK_PX, strict=False)] + [np.zeros(0)])
        out.append((edge, line_pairs(np.append(a + 0.5, np.full(len(ys), a)),
                                     np.append(top, ys),
                                     np.append(a + 0.5, a + lengths), np.append(bottom, ys))))
        return out

    def set_rest(self, rest: float | None) -> None:
        if rest != self.rest:
            self.rest = rest
            self.update()

    def hoverEvent(self, ev: HoverEvent) -> None:  # noqa: N802 (pyqtgraph API)
        """Over the rest line (within :data:`REST_REACH_PX`), its tooltip."""
        _, _, py = self.view_scale()
        near = (not ev.isExit() and self.rest is not None and bool(py)
                and abs(ev.pos().y() - self.rest) / py <= self.REST_REACH_PX)
        tip = f"{self.REST_TIP}: {self.rest:.2f} mm" if near else ""
        if tip != self.toolTip():
            self.setToolTip(tip)


class SegmentBands:
    """The phone segmentation of one plot: shaded bands with their labels, drawn by the
    plot's :class:`PlotBackdrop` (``on_change`` asks it to redraw).

    Bands and edges are one row of pixels, computed for the columns in view and repeated
    down the plot; labels are
    cached ``QStaticText`` drawn in device coordinates, so they keep their size at any zoom
    and are left out where the band is too narrow for them.
    """

    def __init__(self, edges_only: bool = False,
                 on_change: Callable[[], None] = lambda: None) -> None:
        self.on_change = on_change
        self.edges_only = edges_only  # the boundaries alone (over the acoustic panes)
        #: draw the labels (not when the tier pane above the plots shows them already:
        #: the same labels in every plot cost a tenth of each frame of a pan)
        self.show_labels = True
        self.starts = np.zeros(0)
        self.ends = np.zeros(0)
        self._content = 0  # the segmentation's hash: plots showing the same share its image
        self.labels: list[str] = []
        self.selected = np.zeros(0, dtype=bool)
        self.font = QtGui.QFont()
        self.font.setPointSizeF(8.0)
        self._texts: list[QtGui.QStaticText] = []
        self._widths = np.zeros(0)
        self._ascent = QtGui.QFontMetricsF(self.font).ascent()

    def set_segments(self, starts: np.ndarray, ends: np.ndarray, labels: list[str],
                     selected: np.ndarray) -> None:
        same_labels = labels == self.labels  # a boundary dragged: the labels stay laid out
        self.starts, self.ends, self.labels = starts, ends, labels
        self._content = hash((np.asarray(starts, dtype=float).tobytes(),
                              np.asarray(ends, dtype=float).tobytes()))
        if not same_labels or len(self._texts) != len(labels):
            fm = QtGui.QFontMetricsF(self.font)
            self._texts = [static_text(lab, self.font) for lab in labels]
            self._widths = np.asarray([fm.horizontalAdvance(lab) for lab in labels],
                                      dtype=float)
        self.selected = selected
        self.on_change()

    def set_selected(self, selected: np.ndarray) -> None:
        if not np.array_equal(selected, self.selected):
            self.selected = selected
            self.on_change()

    def segment_at(self, x: float) -> int | None:
        hit = np.nonzero((self.starts <= x) & (x < self.ends))[0]
        return int(hit[0]) if hit.size else None

    def _image(self, scale: float, offset: float, c0: int, c1: int, rows: int,
               ) -> QtGui.QImage:
        """The strip of columns c0..c1 as an image ``rows`` high (its one row repeated), or
        one row high (drawn stretched down the plot) where that would exceed
        :data:`FULL_IMAGE_PX`: stretching the row cost the raster engine about five times
        copying the whole image. Cached by its contents: the plots that show the same
        segmentation at the same time scale and height share it, and those of other heights
        its row."""
        rows = rows if rows * (c1 - c0) <= FULL_IMAGE_PX else 1
        of_row = (self._content, self.selected.tobytes(), self.edges_only, scale, offset, c0,
                  c1)
        key = (*of_row, rows)
        got = _BAND_IMAGES.get(key)
        if got is None:
            row = _BAND_ROWS.get(of_row)
            if row is None:
                if len(_BAND_ROWS) >= 16:
                    _BAND_ROWS.clear()
                row = _BAND_ROWS[of_row] = self.strip(scale, offset, c0, c1)
            pixels = np.ascontiguousarray(np.broadcast_to(row, (rows, row.size)))
            # an opaque strip is copied, not blended: a fifth of the time
            fmt = QtGui.QImage.Format.Format_ARGB32_Premultiplied if self.edges_only \
                else QtGui.QImage.Format.Format_RGB32
            img = QtGui.QImage(pixels.data, row.size, rows, 4 * row.size, fmt)
            if len(_BAND_IMAGES) >= 16 or pixels.size + sum(
                    a.size for _, a in _BAND_IMAGES.values()) > 4 * FULL_IMAGE_PX:
                _BAND_IMAGES.clear()
            got = _BAND_IMAGES[key] = (img, pixels)  # the image draws from the array
        return got[0]

    def strip(self, scale: float, offset: float, c0: int, c1: int) -> np.ndarray:
        """The bands and edges of device columns ``c0 <= c < c1`` as premultiplied ARGB
        (one value per column), for a time axis drawn at ``x_px = scale * t + offset``; the
        bands of a channel plot on its :data:`BACKGROUND` (opaque), the edges alone as they
        are (over a pane's image)."""
        t = (np.arange(c0, c1) + 0.5 - offset) / scale
        n = len(self.starts)
        k = np.searchsorted(self.starts, t, side="right") - 1
        kc = np.clip(k, 0, max(n - 1, 0))
        inside = (k >= 0) & (t < self.ends[kc])
        out = np.zeros(c1 - c0, dtype=np.uint32)
        if not self.edges_only:
            sel = inside & self.selected[kc]
            out[inside & (kc % 2 == 1) & ~sel] = _premultiplied(BAND_B)
            out[sel] = _premultiplied(BAND_SEL)
        cols = np.floor(scale * self.starts + offset).astype(np.int64) - c0
        cols = cols[(cols >= 0) & (cols < c1 - c0)]
        out[cols] = _over(_premultiplied(BAND_EDGE), out[cols])
        if not self.edges_only:  # the plot's first layer: on its background, opaque
            out = _over(out, _premultiplied(BACKGROUND))
        return out

    def draw(self, p: QtGui.QPainter, vr: QtCore.QRectF) -> None:
        """Into ``p`` (in view coordinates) for the view rect ``vr``."""
        if not len(self.starts):
            return
        top, h = vr.top(), vr.height()
        tr = p.transform()
        # the bands and edges are vertical: one row of pixels repeated down the plot (drawn
        # as rectangles and lines they cost a third of each frame), shared by the plots
        # that show the same segmentation at the same time scale and height
        # in the device's own pixels (two per logical pixel on a HiDPI screen)
        ratio = p.device().devicePixelRatioF() if p.device() is not None else 1.0
        scale, offset = tr.m11() * ratio, tr.m31() * ratio
        a, b = sorted((scale * vr.left() + offset, scale * vr.right() + offset))
        c0, c1 = int(np.floor(a)), int(np.ceil(b))
        y0, y1 = sorted((tr.map(QtCore.QPointF(0, top)).y(),
                         tr.map(QtCore.QPointF(0, top + h)).y()))
        r0, r1 = int(round(y0 * ratio)), int(round(y1 * ratio))
        if c1 <= c0 or r1 <= r0 or scale == 0:
            return
        img = self._image(scale, offset, c0, c1, r1 - r0)
        p.save()
        p.resetTransform()
        p.drawImage(QtCore.QRectF(c0 / ratio, r0 / ratio, (c1 - c0) / ratio, (r1 - r0) / ratio),
                    img)
        p.restore()
        if self.edges_only or not self.show_labels:
            return
        # labels in device coordinates so they keep their size whatever the zoom
        # only the segments in view: a zoomed-in long recording has thousands outside it
        i0, i1 = visible_slice(self.starts, self.ends, vr.left(), vr.right())
        xs = tr.m11() * self.starts[i0:i1] + tr.m31()
        xe = tr.m11() * self.ends[i0:i1] + tr.m31()
        y_top = min(tr.map(QtCore.QPointF(0, top)).y(), tr.map(QtCore.QPointF(0, top + h)).y())
        fits = np.nonzero(self._widths[i0:i1] + 2 <= np.abs(xe - xs))[0]
        p.save()
        p.resetTransform()
        p.setFont(self.font)
        colour = None
        for j in fits:
            i = i0 + j
            want = LABEL_SEL_COLOUR if self.selected[i] else LABEL_COLOUR
            if want is not colour:
                p.setPen(want)
                colour = want
            p.drawStaticText(QtCore.QPointF(0.5 * (xs[j] + xe[j]) - 0.5 * self._widths[i],
                                            y_top + 2), self._texts[i])
        p.restore()
