"""The time cursor: a line across every plot (drag it, or click a plot to move it) and a
readout of the data and the model at the cursor.

The cursor's time lives in the document (:attr:`Document.cursor_time`); everything here
follows :attr:`Document.cursorMoved`; playback moves it (:class:`gui.audio.PlaybackClock`).
"""

from __future__ import annotations

from collections.abc import Callable

import numpy as np
import pyqtgraph as pg
from pyqtgraph.GraphicsScene.mouseEvents import HoverEvent, MouseDragEvent
from PySide6 import QtCore, QtGui, QtWidgets

from core.recording import Recording

from .document import Document
from .plot_items import CURSOR_HOVER_PEN, CURSOR_PEN


class CursorLine(QtWidgets.QGraphicsRectItem):
    """The cursor: one vertical line down the whole stack of plots at the document's cursor
    time; drag it to move the cursor.

    One item in the scene, not a line per plot: a line per plot recomputed its extent in
    every plot on every frame of a zoom or a pan. The item is a thin rectangle (the width
    the mouse can grab) whose geometry Qt keeps; only its paint is ours.
    """

    GRAB_PX = 4.0  # on each side of the line

    def __init__(self, doc: Document, plots: list[pg.PlotItem]) -> None:
        super().__init__()
        self.doc = doc
        self.views = [p.getViewBox() for p in plots]
        self.t = float(doc.cursor_time)
        self.hover = False
        self.setPen(QtGui.QPen(QtCore.Qt.PenStyle.NoPen))
        self.setZValue(1000)
        self.setAcceptHoverEvents(True)
        self.setCursor(QtCore.Qt.CursorShape.SizeHorCursor)
        self.setToolTip("time cursor: drag it, or click a plot to move it")
        first = self.views[0]
        first.sigXRangeChanged.connect(self.place)
        for vb in (first, self.views[-1]):
            vb.sigResized.connect(self.place)
        doc.cursorMoved.connect(self.show_at)
        first.scene().addItem(self)
        self.place()

    def remove(self) -> None:
        """Out of the scene and deaf to the document (the plots are being rebuilt)."""
        self.doc.cursorMoved.disconnect(self.show_at)
        if self.scene() is not None:
            self.scene().removeItem(self)

    def value(self) -> float:
        """The time (s) the line is drawn at."""
        return self.t

    def show_at(self, t: float) -> None:
        if t != self.t:
            self.t = float(t)
            self.place()

    def place(self, *_: object) -> None:
        """Over the time ``t`` in the plots' current range, from the top plot to the last."""
        first, last = self.views[0], self.views[-1]
        (x0, x1), _ = first.viewRange()
        top, bottom = first.sceneBoundingRect(), last.sceneBoundingRect()
        inside = x1 > x0 and x0 <= self.t <= x1 and top.width() > 0
        self.setVisible(inside)
        if inside:
            x = top.left() + (self.t - x0) / (x1 - x0) * top.width()
            g = self.GRAB_PX
            self.setRect(QtCore.QRectF(x - g, top.top(), 2 * g, bottom.bottom() - top.top()))

    def paint(self, p: QtGui.QPainter, *args: object) -> None:
        r = self.rect()
        p.setPen(CURSOR_HOVER_PEN if self.hover else CURSOR_PEN)
        x = r.center().x()
        p.drawLine(QtCore.QLineF(x, r.top(), x, r.bottom()))

    def hoverEvent(self, ev: HoverEvent) -> None:  # noqa: N802 (pyqtgraph API)
        hover = not ev.isExit() and ev.acceptDrags(QtCore.Qt.MouseButton.LeftButton)
        if hover != self.hover:
            self.hover = hover
            self.update()

    def mouseDragEvent(self, ev: MouseDragEvent) -> None:  # noqa: N802 (pyqtgraph API)
        if ev.button() != QtCore.Qt.MouseButton.LeftButton:
            ev.ignore()
            return
        ev.accept()
        self.doc.set_cursor(float(self.views[0].mapSceneToView(ev.scenePos()).x()))


def values_at(recording: Recording, t: float, models: dict[str, np.ndarray],
              ) -> dict[str, tuple[float | None, float | None]]:
    """Per channel, (recorded, model) at the frame nearest to ``t`` (None where missing)."""
    times = np.asarray(recording.times)
    k = int(np.clip(np.searchsorted(times, t), 0, len(times) - 1))
    if k > 0 and abs(times[k - 1] - t) <= abs(times[k] - t):
        k -= 1
    out: dict[str, tuple[float | None, float | None]] = {}
    for ch, data in recording.channels.items():
        if data is None:
            continue
        d = float(data[k])
        m = models.get(ch)
        out[ch] = (d if np.isfinite(d) else None,
                   None if m is None or k >= len(m) else float(m[k]))
    return out


def _mm(v: float | None) -> str:
    return "\u2013" if v is None else f"{v:.2f}"


class CursorReadout(QtWidgets.QLabel):
    """Time, and per channel the recorded and the model value, at the cursor."""

    def __init__(self, doc: Document, models: Callable[[], dict[str, np.ndarray]]) -> None:
        super().__init__()
        self.doc, self.models = doc, models
        self.setObjectName("cursor_readout")
        self.setStyleSheet("background: white; padding: 2px 8px; font-size: 9pt")
        self.setToolTip("at the time cursor: recorded / model value per channel (mm)")
        self.setWordWrap(True)  # a narrow window breaks it between channels
        self.values: dict[str, tuple[float | None, float | None]] = {}
        doc.cursorMoved.connect(lambda _t: self.refresh())
        doc.changed.connect(lambda *_: self.refresh())
        doc.recordingsChanged.connect(self.refresh)

    def refresh(self) -> None:
        rec, t = self.doc.recording, self.doc.cursor_time
        if rec is None:
            self.values = {}
            self.setText("")
            return
        self.values = values_at(rec, t, self.models())
        seg = next((s for s in rec.phones if s.start <= t < s.end), None)
        where = f" in {seg.label}" if seg is not None else ""
        parts = [f"<b>{t:.3f} s</b>{where}"] + [
            f"{ch}&nbsp;<span style='color:#282828'>{_mm(d)}</span>/"
            f"<span style='color:#005ab5'>{_mm(m)}</span>"
            for ch, (d, m) in self.values.items()]
        text = " &nbsp; ".join(parts)  # a channel's entry never breaks across lines
        if text != self.text():
            self.setText(text)
