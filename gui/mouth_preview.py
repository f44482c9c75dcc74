"""The mouth preview: the model's mouth and the recorded one at the document's time cursor.

Two columns, *model* and *recorded*, each a frontal lip contour (opening LO, width LW) above a
midsagittal profile (lip protrusion ULP / LLP and height ULO / LLO, jaw JO), drawn from
:func:`core.mouth.mouth_shape` on the channels' displacements from rest at
:attr:`Document.cursor_time`. It follows :attr:`Document.cursorMoved`, so it moves with
whatever moves the cursor (the scrub slider under it, playback); channels the recording lacks
are drawn at rest and named under the drawing.
"""

from __future__ import annotations

import numpy as np
import pyqtgraph as pg
from PySide6 import QtCore, QtGui, QtWidgets

from core.mouth import MouthShape, mouth_shape
from core.params import CHANNELS
from core.timings import PHONES_FORMAT

from .curves import data_at, model_at, segments_of
from .document import ALL, Document

#: the mouth opening's fill, the same in both columns (tests look for it)
OPENING_COLOR = QtGui.QColor(70, 16, 24)
#: (outline, lip fill) of each column: the plots' model blue and recorded dark grey
MODEL_COLORS = (QtGui.QColor(0, 90, 181), QtGui.QColor(158, 202, 240))
DATA_COLORS = (QtGui.QColor(40, 40, 40), QtGui.QColor(200, 200, 200))
COLUMNS = ("model", "recorded")
#: the preview follows value changes (a slider drag) at most this often (ms); the cursor
#: (scrubbing, playback) it follows at once
REDRAW_MS = 30

#: what each view shows (mm, x and y ranges)
FRONTAL_RANGE = ((-36.0, 36.0), (-22.0, 22.0))
PROFILE_RANGE = ((-8.0, 20.0), (-40.0, 35.0))
#: the height (px) of a column's title: the rest of a low dock goes to the drawings (the
#: views' names are written in their corner, not in rows of their own)
TITLE_PX = 18


def _same(now: tuple, then: tuple | None) -> bool:
    """Whether ``now`` holds the very objects of ``then`` (what a drawing was made from)."""
    return then is not None and all(a is b for a, b in zip(now, then, strict=True))


def _polygon(points: np.ndarray) -> QtGui.QPolygonF:
    pts = np.asarray(points, dtype=float).reshape(-1, 2)
    return pg.functions.arrayToQPolygonF(pts[:, 0], pts[:, 1])


def _path(points: np.ndarray) -> QtGui.QPainterPath:
    path = QtGui.QPainterPath()
    path.addPolygon(_polygon(points))
    return path


class MouthView:
    """One column: the frontal and profile views of one mouth, redrawn from a shape."""

    def __init__(self, layout: pg.GraphicsLayout, column: int, title: str,
                 colors: tuple[QtGui.QColor, QtGui.QColor]) -> None:
        line, fill = colors
        self.title = layout.addLabel(title, row=0, col=column, color=line.name(), size="9pt")
        self.title.setMaximumHeight(TITLE_PX)
        self.frontal = self._view(layout, 1, column, FRONTAL_RANGE)
        self.profile = self._view(layout, 2, column, PROFILE_RANGE)
        rest_pen = QtGui.QPen(QtGui.QColor(150, 150, 150), 0, QtCore.Qt.PenStyle.DashLine)
        rest_pen.setCosmetic(True)
        rest = mouth_shape({})  # the neutral mouth, dashed behind: what moved from rest
        for vb, outline in ((self.frontal, rest.lips), (self.profile, rest.upper_lip),
                            (self.profile, rest.lower_lip)):
            ghost = QtWidgets.QGraphicsPathItem(_path(outline))
            ghost.setPen(rest_pen)
            ghost.setZValue(10)
            vb.addItem(ghost)
        pen = QtGui.QPen(line, 0)
        pen.setCosmetic(True)
        pen.setWidthF(1.6)
        self.lips = self._item(self.frontal, pen, fill)
        self.opening = self._item(self.frontal, QtGui.QPen(QtCore.Qt.PenStyle.NoPen),
                                  OPENING_COLOR)
        self.upper = self._item(self.profile, pen, fill)
        self.lower = self._item(self.profile, pen, fill)
        self.nose = QtWidgets.QGraphicsPathItem()
        self.nose.setPen(pen)
        self.profile.addItem(self.nose)

    @staticmethod
    def _view(layout: pg.GraphicsLayout, row: int, col: int,
              ranges: tuple[tuple[float, float], tuple[float, float]]) -> pg.ViewBox:
        vb = layout.addViewBox(row=row, col=col, lockAspect=True, enableMouse=False)
        vb.setRange(xRange=ranges[0], yRange=ranges[1], padding=0.0)
        vb.setBackgroundColor((250, 247, 244))
        vb.setMenuEnabled(False)
        return vb

    @staticmethod
    def _item(vb: pg.ViewBox, pen: QtGui.QPen, fill: QtGui.QColor
              ) -> QtWidgets.QGraphicsPolygonItem:
        item = QtWidgets.QGraphicsPolygonItem()
        item.setPen(pen)
        item.setBrush(QtGui.QBrush(fill))
        vb.addItem(item)
        return item

    def draw(self, shape: MouthShape) -> None:
        self.lips.setPolygon(_polygon(shape.lips))
        self.opening.setPolygon(_polygon(shape.opening))
        self.upper.setPolygon(_polygon(shape.upper_lip))
        self.lower.setPolygon(_polygon(shape.lower_lip))
        self.nose.setPath(_path(shape.nose))


class MouthPreview(QtWidgets.QWidget):
    """The dockable preview; ``view`` is the drawing, ``slider`` scrubs the cursor (ms)."""

    def __init__(self, doc: Document, parent: QtWidgets.QWidget | None = None) -> None:
        super().__init__(parent)
        self.doc = doc
        lay = QtWidgets.QVBoxLayout(self)
        lay.setContentsMargins(4, 4, 4, 4)
        self.view = pg.GraphicsLayoutWidget()
        self.view.setBackground("w")
        self.view.setMinimumSize(200, 150)
        self.view.setToolTip("the mouth at the time cursor: the model (left) and the "
                             "recording (right), each from the front and from the side; "
                             "displacements from rest applied to a neutral mouth")
        layout = self.view.ci
        layout.setContentsMargins(1, 1, 1, 1)
        layout.layout.setSpacing(3)
        self.model_view = MouthView(layout, 0, "model", MODEL_COLORS)
        self.data_view = MouthView(layout, 1, "recorded", DATA_COLORS)
        for vb, text in ((self.model_view.frontal, "front"),
                         (self.model_view.profile, "side, facing right")):
            name = QtWidgets.QGraphicsSimpleTextItem(text, vb)  # in the view's top left
            font = name.font()
            font.setPointSizeF(7.0)
            name.setFont(font)
            name.setBrush(QtGui.QColor(120, 120, 120))
            name.setPos(3, 1)
            name.setZValue(20)
        layout.layout.setRowStretchFactor(1, 2)
        layout.layout.setRowStretchFactor(2, 3)
        lay.addWidget(self.view, 1)
        row = QtWidgets.QHBoxLayout()
        self.slider = QtWidgets.QSlider(QtCore.Qt.Orientation.Horizontal)
        self.slider.setToolTip("move the time cursor (ms)")
        self.time_label = QtWidgets.QLabel()
        self.time_label.setMinimumWidth(150)
        row.addWidget(self.slider, 1)
        row.addWidget(self.time_label)
        lay.addLayout(row)
        self.note = QtWidgets.QLabel()
        self.note.setWordWrap(True)
        self.note.setStyleSheet("color: #555; font-size: 9pt")
        lay.addWidget(self.note)
        self.slider.valueChanged.connect(lambda ms: self.doc.set_cursor(ms / 1000.0))
        doc.cursorMoved.connect(self._on_cursor)
        #: the model's values at the cursor, and for what (recording, time, preset) they are
        self._model: dict[str, float] = {}
        self._model_for: tuple | None = None
        self._data_for: tuple | None = None
        self._pending = QtCore.QTimer(self)
        self._pending.setSingleShot(True)
        self._pending.setInterval(REDRAW_MS)
        self._pending.timeout.connect(self.redraw)
        doc.changed.connect(self._on_changed)
        doc.recordingsChanged.connect(self._on_recordings)
        self._on_recordings()

    def sizeHint(self) -> QtCore.QSize:  # noqa: N802 (Qt API)
        """A fixed hint: the dock's width never waits on the drawing's own layout."""
        return QtCore.QSize(260, 380)

    # -- reactions ------------------------------------------------------------------------
    def _on_recordings(self) -> None:
        rec = self.doc.recording
        with QtCore.QSignalBlocker(self.slider):
            if rec is None:
                self.slider.setRange(0, 0)
            else:
                self.slider.setRange(int(round(rec.t0 * 1000)), int(round(rec.end * 1000)))
        self.doc.set_cursor(self.doc.cursor_time)  # clamp to this recording
        self._on_cursor(self.doc.cursor_time)

    def _on_changed(self, _phoneme: str, channel: str) -> None:
        """A value changed: the model is recomputed on that channel only (a slider step), at
        most every :data:`REDRAW_MS` while values keep changing (a slider drag)."""
        if channel == ALL:
            self._model_for = None
        else:
            self._model.pop(channel, None)
        if not self._pending.isActive():
            self._pending.start()

    def _on_cursor(self, t: float) -> None:
        self._pending.stop()
        with QtCore.QSignalBlocker(self.slider):
            self.slider.setValue(int(round(t * 1000)))
        self.redraw()

    def showEvent(self, ev: QtGui.QShowEvent) -> None:  # noqa: N802 (Qt API)
        super().showEvent(ev)
        self.redraw()

    # -- drawing --------------------------------------------------------------------------
    def redraw(self) -> None:
        """Draw both mouths at the cursor (skipped while the preview is hidden)."""
        if not self.isVisible():
            return
        rec = self.doc.recording
        t = self.doc.cursor_time
        if rec is None:
            self._model_for = self._data_for = None
            self.model_view.draw(mouth_shape({}))
            self.data_view.draw(mouth_shape({}))
            self.time_label.setText("no recording")
            self.note.setText("")
            return
        key = (rec, t, self.doc.preset)
        if not _same(key, self._model_for):
            self._model, self._model_for = {}, key
        todo = [c for c in CHANNELS if c not in self._model]
        if todo:
            self._model.update(model_at(self.doc.preset, rec, t, todo))
        model = self._model
        data = data_at(rec, t)
        self.model_view.draw(mouth_shape(model))
        if not _same((rec, t), self._data_for):
            self.data_view.draw(mouth_shape(data))  # not on a slider step: it did not move
            self._data_for = (rec, t)
        phone = next((s.label for s in segments_of(rec) if s.start <= t < s.end), "")
        self.time_label.setText(f"{t:.3f} s" + (f"  {phone}" if phone else ""))
        self.note.setText(self._missing_text(rec, data))

    def _missing_text(self, rec: object, data: dict[str, float]) -> str:
        if getattr(rec, "format", "") == PHONES_FORMAT:
            return "recorded: none (synthesised from phones): drawn at rest"
        lacking = [c for c in CHANNELS if c not in data]
        if not lacking:
            return ""
        return f"recorded: no {', '.join(lacking)} here: drawn at rest"
