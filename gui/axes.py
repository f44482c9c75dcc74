"""The axes of the channel plots and the acoustic panes, drawn with as little work per frame
as a zoom or a pan allows: :class:`ValueAxis` (the values, on the left) and :class:`TimeAxis`
(the shared time axis under the plots)."""

from __future__ import annotations

import numpy as np
import pyqtgraph as pg
from PySide6 import QtCore, QtGui

from .plot_items import line_pairs, static_text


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

    def fit_title(self, full: str, short: str, room: float) -> None:
        """Title the axis ``full`` ("LO v (mm/s)") where the rotated text fits in ``room``
        px (its plot's height), else ``short`` ("LO v"): the titles of a small window's
        plots ran into each other."""
        fits = QtGui.QFontMetricsF(self.label.font()).horizontalAdvance(full) + 4 <= room
        text = full if fits else short
        if text != self.labelText:
            self.setLabel(text)
            self.resizeEvent()  # centred again: pyqtgraph places it for the text it had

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
        #: what :meth:`_drawn` last made, and what for
        self._drawn_key: tuple | None = None
        self._drawn_value: tuple[list[QtGui.QPainterPath], list[tuple[QtCore.QRectF, str]]] \
            = ([], [])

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

    def _drawn(self, bounds: QtCore.QRectF,
               ) -> tuple[list[QtGui.QPainterPath], list[tuple[QtCore.QRectF, str]]]:
        """:meth:`layout`, the tick marks as one path per level: kept while what it reads is
        as it was (the range, the geometry and the bounding rect the labels must fit in, the
        font, the style, the tick spacing and density, the scale, the log mode), remade when
        any of it changes (a boundary or a target dragged repaints the axis with the plots
        over it, on the same range)."""
        st = self.style
        font = st["tickFont"] or QtGui.QFont()
        key = (tuple(self.range), bounds.getRect(), self.boundingRect().getRect(), font.key(),
               st["tickLength"], tuple(st["tickTextOffset"]), st["maxTickLevel"],
               st["maxTextLevel"], st["showValues"], tuple(map(tuple, st["textFillLimits"])),
               self.scale, self.autoSIPrefixScale, self.logMode, repr(self._tickSpacing),
               self._tickDensity)
        if key != self._drawn_key:
            ticks, labels = self.layout()
            top = bounds.top()
            marks = [line_pairs(xs, top, xs, top + st["tickLength"] / (i * 0.5 + 1))
                     for i, xs in enumerate(ticks)]
            self._drawn_key, self._drawn_value = key, (marks, labels)
        return self._drawn_value

    def paint(self, p: QtGui.QPainter, *args: object) -> None:
        if self._tickLevels is not None:  # fixed ticks (setTicks): pyqtgraph's own way
            super().paint(p, *args)
            return
        bounds = self.mapRectFromParent(self.geometry())
        top = bounds.top()
        marks, labels = self._drawn(bounds)
        p.setRenderHint(QtGui.QPainter.RenderHint.Antialiasing, False)
        p.setRenderHint(QtGui.QPainter.RenderHint.TextAntialiasing, True)
        p.setPen(self.pen())
        p.drawLine(QtCore.QLineF(bounds.left() - 1, top + 1, bounds.right() + 1, top + 1))
        for i, path in enumerate(marks):  # pointing into the plot, fainter per level
            pen = QtGui.QPen(self.tickPen())
            colour = QtGui.QColor(pen.color())
            colour.setAlpha(int(255 / (i + 1)))
            pen.setColor(colour)
            p.setPen(pen)
            p.drawPath(path)
        if labels:
            font = self.style["tickFont"] or QtGui.QFont()
            p.setFont(font)
            p.setPen(self.textPen())
            for rect, s in labels:
                p.drawStaticText(rect.topLeft(), self._text(s, font)[0])
