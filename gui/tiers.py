"""Word and phone tiers drawn as phonetic software draws them: one row per tier, a boundary
line at every segment edge and the label centred in its interval; a segment too narrow for
its label shows it as a tooltip."""

from __future__ import annotations

from collections.abc import Callable

import numpy as np
import pyqtgraph as pg
from pyqtgraph.GraphicsScene.mouseEvents import HoverEvent
from PySide6 import QtCore, QtGui

from .curves import visible_slice
from .plot_items import line_pairs, static_text

TIER_EDGE = QtGui.QColor(30, 30, 30)
TIER_TEXT = QtGui.QColor(20, 20, 20)
PAUSE_TEXT = QtGui.QColor(140, 140, 140)
TIER_LINE = QtGui.QColor(170, 170, 170)

Interval = tuple[float, float, str]


class TierItem(pg.GraphicsObject):
    """Two tiers in view coordinates y 1..2 (words) and 0..1 (phones)."""

    def __init__(self) -> None:
        super().__init__()
        self.rows: list[tuple[np.ndarray, np.ndarray, list[str], np.ndarray]] = []
        self.font = QtGui.QFont()
        self.font.setPointSizeF(9.0)
        self._fm = QtGui.QFontMetricsF(self.font)
        self._texts: list[list[QtGui.QStaticText]] = []  # per row, its labels laid out once
        #: every label's width (px) measured so far: a drag's previews set the tiers again
        #: and again with the same labels (their laid-out texts are kept by static_text)
        self._widths: dict[str, float] = {}
        self.setAcceptHoverEvents(True)

    def set_tiers(self, words: list[Interval], phones: list[Interval],
                  is_pause: Callable[[str], bool]) -> None:
        """``words`` on the upper row, ``phones`` on the lower; pauses in grey."""
        self.prepareGeometryChange()
        self.rows = []
        for tier in (phones, words):
            starts = np.asarray([a for a, _, _ in tier], dtype=float)
            ends = np.asarray([b for _, b, _ in tier], dtype=float)
            labels = [lab for _, _, lab in tier]
            widths = np.asarray([self._width(lab) for lab in labels], dtype=float)
            self.rows.append((starts, ends, labels, widths))
        self._texts = [[static_text(lab, self.font) for lab in row[2]] for row in self.rows]
        pause = {lab: is_pause(lab) for row in self.rows for lab in set(row[2])}  # once each
        self._pause = [[pause[lab] for lab in row[2]] for row in self.rows]
        self.update()

    def _width(self, label: str) -> float:
        """``label``'s width (px) in the tiers' font."""
        w = self._widths.get(label)
        if w is None:
            w = self._widths[label] = self._fm.horizontalAdvance(label)
        return w

    def boundingRect(self) -> QtCore.QRectF:  # noqa: N802 (Qt API)
        ends = [r[1][-1] for r in self.rows if len(r[1])]
        starts = [r[0][0] for r in self.rows if len(r[0])]
        if not ends:
            return QtCore.QRectF()
        return QtCore.QRectF(min(starts), 0.0, max(ends) - min(starts), 2.0)

    def segment_at(self, x: float, y: float) -> Interval | None:
        """The interval under (x, y) in view coordinates."""
        row = int(np.clip(np.floor(y), 0, len(self.rows) - 1)) if self.rows else -1
        if row < 0:
            return None
        starts, ends, labels, _ = self.rows[row]
        hit = np.nonzero((starts <= x) & (x < ends))[0]
        return (float(starts[hit[0]]), float(ends[hit[0]]), labels[hit[0]]) if hit.size else None

    def paint(self, p: QtGui.QPainter, *args: object) -> None:
        tr = p.transform()
        p.save()
        p.resetTransform()
        p.setRenderHint(QtGui.QPainter.RenderHint.Antialiasing, False)
        p.setFont(self.font)
        line = QtGui.QPen(TIER_LINE)
        line.setCosmetic(True)
        edge = QtGui.QPen(TIER_EDGE)
        edge.setCosmetic(True)
        vr = self.viewRect()
        for k, (starts, ends, _, widths) in enumerate(self.rows):
            y0 = tr.map(QtCore.QPointF(0, k + 1)).y()
            y1 = tr.map(QtCore.QPointF(0, k)).y()
            p.setPen(line)
            p.drawLine(QtCore.QPointF(-1e5, y1), QtCore.QPointF(1e5, y1))
            # only the intervals in view: a long recording has thousands outside it
            i0, i1 = (0, len(starts)) if vr is None else visible_slice(
                starts, ends, vr.left(), vr.right())
            xs = tr.m11() * starts[i0:i1] + tr.m31()
            xe = tr.m11() * ends[i0:i1] + tr.m31()
            # the boundaries, both ends of every interval (words may have gaps between
            # them), as one path of separate lines (one call, not one per line)
            bx = np.unique(np.concatenate([xs, xe]))
            p.setPen(edge)
            p.drawPath(line_pairs(bx, y0, bx, y1))
            # a label is centred in the part of its interval in view (zoomed into one
            # segment, its label stays on screen), if it fits there
            if vr is not None:
                lo, hi = sorted(tr.m11() * x + tr.m31() for x in (vr.left(), vr.right()))
                xs, xe = np.clip(xs, lo, hi), np.clip(xe, lo, hi)
            fits = np.nonzero(widths[i0:i1] + 4 <= np.abs(xe - xs))[0]
            ym = 0.5 * (y0 + y1) - 0.65 * self._fm.ascent()  # the static text's top
            colour = None
            for j in fits.tolist():
                i = i0 + j
                want = PAUSE_TEXT if self._pause[k][i] else TIER_TEXT
                if want is not colour:
                    p.setPen(want)
                    colour = want
                p.drawStaticText(QtCore.QPointF(0.5 * (xs[j] + xe[j]) - 0.5 * widths[i], ym),
                                 self._texts[k][i])
        p.restore()

    def hoverEvent(self, ev: HoverEvent) -> None:  # noqa: N802 (pyqtgraph API)
        if ev.isExit():
            return
        pos = ev.pos()
        seg = self.segment_at(pos.x(), pos.y())
        if seg is None:
            self.setToolTip("")
            return
        text = f"{seg[2]}  {seg[0]:.3f}\u2013{seg[1]:.3f} s ({(seg[1] - seg[0]) * 1000:.0f} ms)"
        self.setToolTip(text)
