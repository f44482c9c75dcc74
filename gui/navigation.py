"""Navigation in the time plots: the wheel zooms time only (Ctrl+wheel zooms the values),
Shift+drag draws a rubber band to zoom every plot to, dragging the background pans the time
(the values too once the user zoomed them); the value range
follows the data and the model in the visible span (holding still while they fill most of
it)."""

from __future__ import annotations

import numpy as np
import pyqtgraph as pg
from pyqtgraph.GraphicsScene.mouseEvents import MouseDragEvent
from PySide6 import QtCore, QtWidgets

from .time_curve import TimeCurve

Y_ZOOM = QtCore.Qt.KeyboardModifier.ControlModifier
RUBBER_BAND = QtCore.Qt.KeyboardModifier.ShiftModifier
#: while the time range moves, the value range holds as long as the fitted one lies inside it
#: and fills at least this fraction of it
HOLD_Y = 0.6
#: the least margin (px) above and below what the value range fits: half a target's cross
CROSS_PAD_PX = 8.0


class TimeViewBox(pg.ViewBox):
    """A view box for a plot on the shared time axis."""

    #: (start, end) the user zoomed to explicitly (a rubber band): the linked plots fit too
    timeZoomed = QtCore.Signal(float, float)

    def __init__(self, follow_y: bool = True) -> None:
        super().__init__()
        self.follow_y = follow_y
        self.y_manual = False  # the user zoomed the values (Ctrl+wheel): leave them
        #: the curves whose visible part sets the value range
        self.fit_items: list[TimeCurve] = []
        self._y_set_with_x = False  # the last time range came with its fitted value range
        self.disableAutoRange()
        if follow_y:
            self.sigXRangeChanged.connect(lambda *_: self._x_moved())

    def setRange(self, rect: QtCore.QRectF | None = None,  # noqa: N802 (pyqtgraph API)
                 xRange: tuple[float, float] | None = None,  # noqa: N803
                 yRange: tuple[float, float] | None = None,  # noqa: N803
                 padding: float | None = None, update: bool = True,
                 disableAutoRange: bool = True) -> None:  # noqa: N803
        """A new time range (a zoom, a pan, a linked plot following) brings the value range
        that fits it in the same update: one redraw of the plot, not two. The value range
        holds while what is shown still fills most of it (:data:`HOLD_Y`), so that the
        values do not jitter under a pan."""
        if (self.follow_y and not self.y_manual and rect is None and xRange is not None
                and yRange is None and padding == 0):
            fit = self._fitted_y(*xRange)
            if fit is not None and not self._still_fits(fit):
                yRange = fit
            self._y_set_with_x = True
        try:
            super().setRange(rect, xRange, yRange, padding, update, disableAutoRange)
        finally:
            self._y_set_with_x = False

    def _still_fits(self, fit: tuple[float, float]) -> bool:
        _, (y0, y1) = self.viewRange()
        return y0 <= fit[0] and fit[1] <= y1 and fit[1] - fit[0] >= HOLD_Y * (y1 - y0)

    def _x_moved(self) -> None:
        if not self._y_set_with_x:
            self.fit_y()

    def _visible_extent(self, x0: float | None = None,
                        x1: float | None = None) -> tuple[float, float] | None:
        if x0 is None or x1 is None:
            (x0, x1), _ = self.viewRange()
        lo, hi = np.inf, -np.inf
        for item in self.fit_items:
            x, y = item.xData, item.yData
            if x is None or y is None or not len(x):
                continue
            i0, i1 = np.searchsorted(x, [x0, x1])
            seg = y[max(i0 - 1, 0):i1 + 1]
            seg = seg[np.isfinite(seg)]
            if seg.size:
                lo, hi = min(lo, float(seg.min())), max(hi, float(seg.max()))
        return (lo, hi) if hi >= lo else None

    def fit_y(self) -> None:
        """The value range: the data and the model in the visible span, 6 % padding."""
        if not self.follow_y or self.y_manual:
            return
        y = self._fitted_y(*self.viewRange()[0])
        if y is not None:
            self.setYRange(*y, padding=0)

    def _fitted_y(self, x0: float, x1: float) -> tuple[float, float] | None:
        """The value range for the time span x0..x1: its data and model, 6 % padding."""
        ext = self._visible_extent(min(x0, x1), max(x0, x1))
        if ext is None:
            return None
        lo, hi = ext
        # 6 %, and at least the half of a target's cross: a cross at the data's extreme is
        # whole on the plot, and can be taken
        span = max(hi - lo, 1e-3)
        h = self.height()
        pad = 0.06 * span
        if h > 2 * CROSS_PAD_PX:
            pad = max(pad, CROSS_PAD_PX * span / (h - 2 * CROSS_PAD_PX))
        return lo - pad, hi + pad

    def keep_in_view(self) -> None:
        """Refit only when a curve left the value range (a slider step rarely does)."""
        ext = self._visible_extent()
        if ext is None:
            return
        _, (y0, y1) = self.viewRange()
        if ext[0] < y0 or ext[1] > y1:
            self.fit_y()

    def wheelEvent(self, ev: QtWidgets.QGraphicsSceneWheelEvent,  # noqa: N802 (Qt API)
                   axis: int | None = None) -> None:
        if axis is None:
            y_zoom = bool(ev.modifiers() & Y_ZOOM)
            axis = 1 if y_zoom else 0
            if y_zoom:
                self.y_manual = True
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
                    self.timeZoomed.emit(min(a.x(), b.x()), max(a.x(), b.x()))
            else:
                self.updateScaleBox(ev.buttonDownPos(), ev.pos())
            return
        if (axis is None and ev.button() == QtCore.Qt.MouseButton.LeftButton
                and self.follow_y and not self.y_manual):
            axis = 0  # a pan moves the time; the value range follows what is shown
        super().mouseDragEvent(ev, axis=axis)

    def zoom_time(self, start: float, end: float) -> None:
        """Show ``start``..``end`` (s); the value range follows what is shown."""
        self.y_manual = False
        self.setXRange(start, end, padding=0)
        self.fit_y()
