"""The drawn pieces of a channel plot: pens, the segmentation bands, the target crosses.

:class:`PlotBackdrop` draws a plot's segmentation (:class:`SegmentBands`), grid, rest line and
axis edge as one item; :class:`TargetCrossItem`
draws all its target crosses, in device pixels from a cached pixmap, and drags them.
"""

from __future__ import annotations

from collections.abc import Callable

import numpy as np
import pyqtgraph as pg
from pyqtgraph.GraphicsScene.mouseEvents import HoverEvent, MouseClickEvent, MouseDragEvent
from PySide6 import QtCore, QtGui

from .curves import visible_slice
from .time_curve import TimeCurve, covers, runs_of

# colours (colour-blind safe: dark grey data, blue model, orange selection, purple proposal)
DATA_PEN = pg.mkPen((40, 40, 40), width=1.6)
MODEL_PEN = pg.mkPen((0, 90, 181), width=2.2)
PROPOSAL_PEN = pg.mkPen((170, 51, 119), width=2.4, style=QtCore.Qt.PenStyle.DashLine)
DOM_PEN = pg.mkPen((0, 90, 181, 190), width=1, style=QtCore.Qt.PenStyle.DotLine)
RD_PEN = pg.mkPen((0, 140, 100, 140), width=1.0, style=QtCore.Qt.PenStyle.DashDotLine)
SEL_PEN = pg.mkPen((230, 140, 0), width=2, style=QtCore.Qt.PenStyle.DotLine)
OVERLAY_DATA_PEN = pg.mkPen((110, 110, 110, 150), width=1.2)
OVERLAY_MODEL_PEN = pg.mkPen((86, 180, 233, 200), width=1.6)
REST_PEN = pg.mkPen((150, 150, 150, 120), width=1, style=QtCore.Qt.PenStyle.DashLine)
TARGET_PEN = pg.mkPen((0, 90, 181), width=2.4)
TARGET_SEL_PEN = pg.mkPen((230, 120, 0), width=3.0)
TARGET_OUT_PEN = pg.mkPen((213, 0, 0), width=2.4)  # a target outside its bounds
TARGET_OUT_SEL_PEN = pg.mkPen((213, 0, 0), width=3.4)
TARGET_HOVER_PEN = pg.mkPen((200, 0, 120), width=3.0)
CURSOR_PEN = pg.mkPen((200, 0, 0), width=1.5)
CURSOR_HOVER_PEN = pg.mkPen((255, 60, 60), width=3)
#: the plots' background: the bands of a channel plot are drawn on it, opaque
BACKGROUND = QtGui.QColor(255, 255, 255)
BAND_A = QtGui.QColor(0, 0, 0, 0)
BAND_B = QtGui.QColor(0, 0, 0, 16)
BAND_SEL = QtGui.QColor(255, 176, 0, 60)
BAND_EDGE = QtGui.QColor(0, 0, 0, 60)
LABEL_COLOUR = QtGui.QColor(60, 60, 60)
LABEL_SEL_COLOUR = QtGui.QColor(170, 80, 0)


def quiet_axes(plot: pg.PlotItem) -> None:
    """Axes that do no work a time plot does not show: no SI prefixes (the labels carry
    their units), which re-render the label on every range change, and two levels of ticks
    (the third, at a tenth of the major spacing, doubled the time axis's work per frame)."""
    for name in ("left", "bottom", "right", "top"):
        axis = plot.getAxis(name)
        axis.enableAutoSIPrefix(False)
        axis.setStyle(maxTickLevel=1)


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
        self.x, self.y = np.asarray(x, dtype=float), np.asarray(y, dtype=float)
        self._run, first, _ = runs_of(self.x)
        finite = np.isfinite(self.x)
        self._lo, self._hi = np.full(first.size, np.inf), np.full(first.size, -np.inf)
        np.minimum.at(self._lo, self._run[finite], self.x[finite])
        np.maximum.at(self._hi, self._run[finite], self.x[finite])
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


#: band images by (segmentation, selection, kind, time scale, columns): the channel
#: plots show the same bands, so one image serves them all (see SegmentBands._image)
_BAND_IMAGES: dict[tuple, tuple[QtGui.QImage, np.ndarray]] = {}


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


def static_text(text: str, font: QtGui.QFont) -> QtGui.QStaticText:
    """``text`` laid out once in ``font``, to be drawn as often as it is shown."""
    st = QtGui.QStaticText(text)
    st.prepare(QtGui.QTransform(), font)
    return st


def line_pairs(x0: np.ndarray | float, y0: np.ndarray | float, x1: np.ndarray | float,
               y1: np.ndarray | float) -> QtGui.QPainterPath:
    """The separate lines (x0, y0)-(x1, y1) (arrays, or one value for all) as one path: one
    call to draw them all, not one per line."""
    b = np.broadcast_arrays(*(np.asarray(v, dtype=float) for v in (x0, y0, x1, y1)))
    xs = np.column_stack([b[0].ravel(), b[2].ravel()]).ravel()
    ys = np.column_stack([b[1].ravel(), b[3].ravel()]).ravel()
    return pg.arrayToQPath(xs, ys, connect="pairs")


class ValueAxis(pg.AxisItem):
    """A plot's value axis (on the left): its tick labels and its title, and nothing that
    reaches into the plot.

    pyqtgraph's axis draws its line and tick marks at the plot's edge, and its rect reaches
    a few pixels into the plot for them: every frame of a zoom or a pan, which repaints the
    plot, repainted every axis too. Here the line and the marks are drawn by the plot's
    :class:`PlotBackdrop`, inside the plot, and the axis's rect stops :data:`GAP_PX` short of
    it (Qt widens every repainted rect by two pixels).
    """

    GAP_PX = 5

    def __init__(self) -> None:
        super().__init__("left")
        self.setStyle(tickLength=0, tickTextOffset=self.GAP_PX + 2)

    def boundingRect(self) -> QtCore.QRectF:  # noqa: N802 (Qt API)
        return super().boundingRect().adjusted(0, 0, -self.GAP_PX, 0)

    def drawPicture(self, p: QtGui.QPainter, axisSpec: tuple,  # noqa: N802, N803 (pyqtgraph API)
                    tickSpecs: list, textSpecs: list) -> None:  # noqa: N803
        no_line = (QtGui.QPen(QtCore.Qt.PenStyle.NoPen),) + tuple(axisSpec[1:])
        super().drawPicture(p, no_line, [], textSpecs)

    def tick_levels(self, y0: float, y1: float, height: float) -> list[np.ndarray]:
        """The values ticked, coarsest level first: the fixed ticks if the plot set them
        (:meth:`setTicks`), else those pyqtgraph chooses for the range y0..y1."""
        if self._tickLevels is not None:
            return [np.asarray([v for v, _ in level], dtype=float) for level in self._tickLevels]
        return [np.asarray(ticks, dtype=float) for _, ticks in self.tickValues(y0, y1, height)]


class TimeAxis(pg.AxisItem):
    """The time axis under the plots, drawn as pyqtgraph's bottom axis draws it (its line,
    two levels of tick marks pointing into the plot, the major ticks' labels and the minor
    ones' while they fit), but straight onto the screen: the marks as one path, the labels as
    static text laid out once per string.

    pyqtgraph's axis records a new picture on every frame of a zoom or a pan, and measures
    every candidate label of every level to do so: most of a millisecond of each frame.
    """

    def __init__(self) -> None:
        super().__init__("bottom")
        #: the labels laid out (in the font of :attr:`_font_key`), by their text
        self._texts: dict[str, tuple[QtGui.QStaticText, QtCore.QRectF]] = {}
        self._font_key = ""

    def _text(self, s: str, font: QtGui.QFont) -> tuple[QtGui.QStaticText, QtCore.QRectF]:
        """The label ``s`` laid out in ``font``, and its rect as pyqtgraph measures it."""
        got = self._texts.get(s)
        if got is None:
            if len(self._texts) > 1000:
                self._texts.clear()
            st = static_text(s, font)
            br = QtGui.QFontMetricsF(font).boundingRect(
                QtCore.QRectF(0, 0, 100, 100), QtCore.Qt.AlignmentFlag.AlignCenter, s)
            got = self._texts[s] = (st, br)
        return got

    def layout(self) -> tuple[list[np.ndarray], list[tuple[QtCore.QRectF, str]]]:
        """What the axis draws for its range: the tick marks' x (px in the axis), per level,
        and the labels' rects and texts, level by level while they leave room (pyqtgraph's
        ``textFillLimits``), those that would stick out of the axis left out. (Fixed ticks,
        :meth:`setTicks`, are drawn by pyqtgraph's own axis.)"""
        bounds = self.mapRectFromParent(self.geometry())
        (x0, x1), width = self.range, bounds.width()
        if x1 == x0 or width <= 0:
            return [], []
        font = self.style["tickFont"] or QtGui.QFont()
        if font.key() != self._font_key:
            self._texts.clear()
            self._font_key = font.key()
        scale = width / (x1 - x0)
        levels = self.tickValues(x0, x1, width)[:self.style["maxTickLevel"] + 1]
        ticks = [xs[(xs >= 0) & (xs <= width)] for xs in
                 ((np.asarray(values, dtype=float) - x0) * scale for _, values in levels)]
        labels: list[tuple[QtCore.QRectF, str]] = []
        if not self.style["showValues"]:
            return ticks, labels
        br = self.boundingRect()
        text_top = bounds.top() + max(0, self.style["tickLength"]) \
            + self.style["tickTextOffset"][1]
        filled, tallest = 0.0, 0.0
        for i, (spacing, values) in enumerate(levels[:self.style["maxTextLevel"] + 1]):
            keep = [v for v in values if 0 <= (v - x0) * scale <= width]
            strings = self.tickStrings(keep, self.autoSIPrefixScale * self.scale, spacing)
            rects = [self._text(s, font)[1] for s in strings]
            filled += sum(r.width() for r in rects)
            if i > 0 and any(len(labels) >= n and filled / width >= limit
                             for n, limit in self.style["textFillLimits"]):
                break
            for v, s, r in zip(keep, strings, rects, strict=True):
                x = (v - x0) * scale
                rect = QtCore.QRectF(x - r.width() / 2, text_top, r.width(), r.height() * 0.8)
                if br.contains(rect):
                    labels.append((rect, s))
            tallest = max([tallest] + [r.height() * 0.8 for r in rects])
        self._updateMaxTextSize(tallest)
        return ticks, labels

    def paint(self, p: QtGui.QPainter, *args: object) -> None:
        if self._tickLevels is not None:  # fixed ticks (setTicks): pyqtgraph's own way
            super().paint(p, *args)
            return
        ticks, labels = self.layout()
        bounds = self.mapRectFromParent(self.geometry())
        top = bounds.top()
        p.setRenderHint(QtGui.QPainter.RenderHint.Antialiasing, False)
        p.setRenderHint(QtGui.QPainter.RenderHint.TextAntialiasing, True)
        p.setPen(self.pen())
        p.drawLine(QtCore.QLineF(bounds.left() - 1, top + 1, bounds.right() + 1, top + 1))
        for i, xs in enumerate(ticks):  # pointing into the plot, fainter per level
            pen = QtGui.QPen(self.tickPen())
            colour = QtGui.QColor(pen.color())
            colour.setAlpha(int(255 / (i + 1)))
            pen.setColor(colour)
            p.setPen(pen)
            p.drawPath(line_pairs(xs, top, xs, top + self.style["tickLength"] / (i * 0.5 + 1)))
        if labels:
            font = self.style["tickFont"] or QtGui.QFont()
            p.setFont(font)
            p.setPen(self.textPen())
            for rect, s in labels:
                p.drawStaticText(rect.topLeft(), self._text(s, font)[0])


class ViewSizedItem(pg.GraphicsObject):
    """An item as large as its plot's view (it has no transform of its own): its rect is the
    view's range, kept until the range changes (a plot's backdrop, its crosses)."""

    def __init__(self) -> None:
        super().__init__()
        self._view_rect: QtCore.QRectF | None = None

    def boundingRect(self) -> QtCore.QRectF:  # noqa: N802 (Qt API)
        if self._view_rect is None:
            vb = self.getViewBox()
            if vb is None:
                return QtCore.QRectF()
            (x0, x1), (y0, y1) = vb.viewRange()
            self._view_rect = QtCore.QRectF(x0, min(y0, y1), x1 - x0, abs(y1 - y0))
        return self._view_rect

    def viewRangeChanged(self) -> None:  # noqa: N802 (pyqtgraph API)
        self.prepareGeometryChange()
        self._view_rect = None
        self.update()

    def view_scale(self) -> tuple[QtCore.QRectF | None, float, float]:
        """(the view's range as a rect, its units per pixel across, and down): from the
        view's state, current right after a zoom (pyqtgraph's ``viewRect`` and
        ``pixelWidth`` follow the transform, which is updated only when the plot is next
        painted)."""
        vb = self.getViewBox()
        if vb is None:
            return None, 0.0, 0.0
        vr = ViewSizedItem.boundingRect(self)
        w, h = vb.width(), vb.height()
        return vr, (vr.width() / w if w > 0 else 0.0), (vr.height() / h if h > 0 else 0.0)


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
        self.starts, self.ends, self.labels = starts, ends, labels
        self._content = hash((np.asarray(starts, dtype=float).tobytes(),
                              np.asarray(ends, dtype=float).tobytes()))
        fm = QtGui.QFontMetricsF(self.font)
        self._texts = [static_text(lab, self.font) for lab in labels]
        self._widths = np.asarray([fm.horizontalAdvance(lab) for lab in labels], dtype=float)
        self.selected = selected
        self.on_change()

    def set_selected(self, selected: np.ndarray) -> None:
        if not np.array_equal(selected, self.selected):
            self.selected = selected
            self.on_change()

    def segment_at(self, x: float) -> int | None:
        hit = np.nonzero((self.starts <= x) & (x < self.ends))[0]
        return int(hit[0]) if hit.size else None

    def _image(self, scale: float, offset: float, c0: int, c1: int) -> QtGui.QImage:
        """The strip of columns c0..c1 as an image one row high, drawn stretched down the
        plot (cached by its contents: the plots that show the same segmentation at the same
        time scale share it)."""
        key = (self._content, self.selected.tobytes(), self.edges_only, scale, offset, c0, c1)
        got = _BAND_IMAGES.get(key)
        if got is None:
            row = np.ascontiguousarray(self.strip(scale, offset, c0, c1))
            # an opaque strip is copied, not blended: a fifth of the time
            fmt = QtGui.QImage.Format.Format_ARGB32_Premultiplied if self.edges_only \
                else QtGui.QImage.Format.Format_RGB32
            img = QtGui.QImage(row.data, row.size, 1, 4 * row.size, fmt)
            if len(_BAND_IMAGES) >= 16:
                _BAND_IMAGES.clear()
            got = _BAND_IMAGES[key] = (img, row)  # the image draws from the array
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
        # that show the same segmentation at the same time scale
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
        img = self._image(scale, offset, c0, c1)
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
    (within :attr:`REACH` pixels of its centre, the cross as drawn) that the hover had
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
    REACH = SIZE / 2  # px from a cross's centre (either way) that are on it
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
        """The drawn cross nearest to ``pos`` (view coordinates) within :attr:`REACH` px."""
        ks = self.shown_indices()
        _, px, py = self.view_scale()
        if not ks.size or not px or not py:
            return None
        d = np.maximum(np.abs(self.xs[ks] - pos.x()) / px, np.abs(self.ys[ks] - pos.y()) / py)
        j = int(np.argmin(d))
        return int(ks[j]) if d[j] <= self.REACH else None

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
        press there takes. With a button held (the press itself, a drag) the highlight
        stays as it was: what a drag takes is what was highlighted before the press."""
        if not ev.isExit() and not ev.acceptable:
            return  # a button is held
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


def _hex(pen: QtGui.QPen) -> str:
    return pen.color().name()


#: the legend's entries: (colour, what it shows), each colour the pen's that draws it
_KEY = (
    (_hex(DATA_PEN), "\u2501 recorded"),
    (_hex(MODEL_PEN), "\u2501 model (F + rest)"),
    (_hex(DOM_PEN), "\u2504 dominance \u00d7 target (T\u00b7D + rest)"),
    (_hex(TARGET_PEN), "\u2716 target"),
    (_hex(TARGET_HOVER_PEN), "\u2716 target under the pointer (press to drag it)"),
    (_hex(TARGET_SEL_PEN), "\u2716 \u2504 selected phoneme"),
    (_hex(TARGET_OUT_PEN), "\u2716 target outside its bounds"),
    (_hex(PROPOSAL_PEN), "\u254c refinement proposal"),
    (_hex(OVERLAY_MODEL_PEN), "\u2501 overlaid recording"),
    (_hex(REST_PEN), "- - rest"),
    (_hex(CURSOR_PEN), "\u2502 time cursor (drag it)"),
)
#: the legend above the plots (an entry never breaks across lines)
KEY_HTML = " &nbsp; ".join(
    f"<span style='color:{colour}'>{text.replace(' ', '&nbsp;')}</span>"
    for colour, text in _KEY)
