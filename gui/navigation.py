"""Navigation in the time plots: the wheel zooms time only (Ctrl+wheel zooms the values),
Shift+drag draws a rubber band to zoom to, dragging the background pans; the value range
follows the data and the model in the visible span."""

from __future__ import annotations

import pyqtgraph as pg
from pyqtgraph.GraphicsScene.mouseEvents import MouseDragEvent
from PySide6 import QtCore, QtWidgets

Y_ZOOM = QtCore.Qt.KeyboardModifier.ControlModifier
RUBBER_BAND = QtCore.Qt.KeyboardModifier.ShiftModifier


class TimeViewBox(pg.ViewBox):
    """A view box for a plot on the shared time axis."""

    def __init__(self, follow_y: bool = True) -> None:
        super().__init__()
        self.follow_y = follow_y
        self.setDefaultPadding(0.06)  # not the size's: the range holds when the window grows
        if follow_y:
            self.setAutoVisible(y=True)
            self.enableAutoRange(y=True)

    def resizeEvent(self, ev: QtWidgets.QGraphicsSceneResizeEvent) -> None:  # noqa: N802
        super().resizeEvent(ev)
        if self.follow_y and self.autoRangeEnabled()[1]:
            self.updateAutoRange()  # now, not at the next paint: the range is final at once

    def wheelEvent(self, ev: QtWidgets.QGraphicsSceneWheelEvent,  # noqa: N802 (Qt API)
                   axis: int | None = None) -> None:
        if axis is None:
            y_zoom = bool(ev.modifiers() & Y_ZOOM)
            axis = 1 if y_zoom else 0
            if y_zoom and self.follow_y:
                self.disableAutoRange(pg.ViewBox.YAxis)
        super().wheelEvent(ev, axis=axis)

    def mouseDragEvent(self, ev: MouseDragEvent,  # noqa: N802 (pyqtgraph API)
                       axis: int | None = None) -> None:
        if (ev.button() == QtCore.Qt.MouseButton.LeftButton
                and ev.modifiers() & RUBBER_BAND):
            ev.accept()
            if ev.isFinish():
                self.rbScaleBox.hide()
                a, b = self.mapToView(ev.buttonDownPos()), self.mapToView(ev.pos())
                if abs(b.x() - a.x()) > 0:
                    self.zoom_time(min(a.x(), b.x()), max(a.x(), b.x()))
            else:
                self.updateScaleBox(ev.buttonDownPos(), ev.pos())
            return
        super().mouseDragEvent(ev, axis=axis)

    def zoom_time(self, start: float, end: float) -> None:
        """Show ``start``..``end`` (s); the value range follows what is shown."""
        self.setXRange(start, end, padding=0)
        if self.follow_y:
            self.enableAutoRange(y=True)
