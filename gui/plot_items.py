"""The look of the channel plots and what their items share: the pens and colours, the
legend above the plots (:data:`KEY_HTML`, each entry in the colour of the pen that draws it),
and the helpers the items draw with (:func:`static_text`, :func:`line_pairs`,
:class:`ViewSizedItem`).

The items themselves: the axes in :mod:`gui.axes`, a plot's backdrop (bands, grid, rest line)
in :mod:`gui.backdrop`, its curves in :mod:`gui.time_curve`, its target crosses in
:mod:`gui.targets`.
"""

from __future__ import annotations

import numpy as np
import pyqtgraph as pg
from PySide6 import QtCore, QtGui

# colours (colour-blind safe: dark grey data, blue model, orange selection, purple proposal)
DATA_PEN = pg.mkPen((40, 40, 40), width=1.6)
MODEL_PEN = pg.mkPen((0, 90, 181), width=2.2)
PROPOSAL_PEN = pg.mkPen((170, 51, 119), width=2.4, style=QtCore.Qt.PenStyle.DashLine)
DOM_PEN = pg.mkPen((0, 90, 181, 190), width=1, style=QtCore.Qt.PenStyle.DotLine)
RD_PEN = pg.mkPen((0, 140, 100, 140), width=1.0, style=QtCore.Qt.PenStyle.DashDotLine)
SEL_PEN = pg.mkPen((230, 140, 0), width=2, style=QtCore.Qt.PenStyle.DotLine)
RAW_PEN = pg.mkPen((40, 40, 40, 80), width=1.0)  # the raw data under the filtered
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


#: the labels laid out so far, by (text, font): an edited tier lays out again the labels
#: of every segment, which were laid out before
_STATIC_TEXTS: dict[tuple[str, str], QtGui.QStaticText] = {}
_MAX_STATIC_TEXTS = 20_000


def static_text(text: str, font: QtGui.QFont) -> QtGui.QStaticText:
    """``text`` laid out once in ``font``, to be drawn as often as it is shown."""
    key = (text, font.key())
    st = _STATIC_TEXTS.get(key)
    if st is None:
        if len(_STATIC_TEXTS) >= _MAX_STATIC_TEXTS:
            _STATIC_TEXTS.clear()
        st = _STATIC_TEXTS[key] = QtGui.QStaticText(text)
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


def _hex(pen: QtGui.QPen) -> str:
    return pen.color().name()


#: the legend's entries: (colour, what it shows), each colour the pen's that draws it
_KEY = (
    (_hex(DATA_PEN), "\u2501 recorded"),
    (_hex(MODEL_PEN), "\u2501 model (F + rest)"),
    (_hex(DOM_PEN), "\u2504 dominance \u00d7 target (T\u00b7D + rest)"),
    (_hex(TARGET_PEN), "\u2716 target"),
    (_hex(TARGET_HOVER_PEN), "\u2716 under the pointer (drag it)"),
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
