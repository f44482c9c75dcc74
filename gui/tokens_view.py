"""Comparing tokens: every token of a phoneme or a phone sequence in the session, side by side.

One plot per channel on one time axis relative to each token's alignment point (the central
phone's start or centre, or a landmark of its gesture, :mod:`core.tokens`): every token's data
(thin grey) and model (thin blue), and the mean \u00b1 sd of each (thick, over a band). The
curves are displacements from each recording's rest, so that the tokens of several speakers
share the phoneme's target, drawn as a dashed orange line: dragging it moves the target T (one
undo step through the document, as a drag of a target cross on the main plots is) and every
model curve follows during the drag.

All the tokens of a kind are ONE pyqtgraph item (the curves joined with NaN separators,
``connect="finite"``): a drag recomputes the model of its channel only, at the tokens' times.
"""

from __future__ import annotations

import html
from collections.abc import Sequence

import numpy as np
import pyqtgraph as pg
import shiboken6
from PySide6 import QtCore, QtGui, QtWidgets

from core.errors import UserError
from core.measure import token_rows, write_csv
from core.params import CHANNELS
from core.tokens import (
    ALIGNMENTS,
    DEFAULT_AFTER,
    DEFAULT_BEFORE,
    TokenSet,
    check_query,
    find_tokens,
    session_phonemes,
)
from core.values import clamp_magnitude

from .commands import MoveTarget
from .curves import channels_of
from .document import ALL, Document
from .plot_items import BACKGROUND, TARGET_HOVER_PEN

TOKEN_DATA_PEN = pg.mkPen((60, 60, 60, 70), width=1)
TOKEN_MODEL_PEN = pg.mkPen((0, 90, 181, 70), width=1)
MEAN_DATA_PEN = pg.mkPen((30, 30, 30), width=2.4)
MEAN_MODEL_PEN = pg.mkPen((0, 90, 181), width=2.4)
DATA_BAND = QtGui.QColor(60, 60, 60, 45)
MODEL_BAND = QtGui.QColor(0, 90, 181, 45)
TARGET_LINE_PEN = pg.mkPen((230, 120, 0), width=2.4, style=QtCore.Qt.PenStyle.DashLine)
ZERO_PEN = pg.mkPen((150, 150, 150, 160), width=1, style=QtCore.Qt.PenStyle.DotLine)

KEY_HTML = " &nbsp; ".join(
    f"<span style='color:{QtGui.QColor(*c).name()}'>{text}</span>" for c, text in (
        ((90, 90, 90), "\u2500 each token's data"), ((0, 90, 181), "\u2500 each token's model"),
        ((30, 30, 30), "\u2501 mean of the data"), ((0, 90, 181), "\u2501 mean of the model"),
        ((120, 120, 120), "\u2592 \u00b1 1 sd"), ((230, 120, 0), "- - target T (drag it)")))

ALIGNMENT_TITLES = {"start": "phone start", "centre": "phone centre", "onset": "onset",
                    "peak_velocity": "peak velocity", "max_constriction": "max. constriction",
                    "release": "release", "offset": "offset"}


def joined(times: np.ndarray, curves: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Every curve of ``curves`` (tokens x times) one after the other on ``times``, a NaN
    between two: what one item with ``connect="finite"`` draws as separate lines."""
    n = curves.shape[0]
    x = np.tile(np.append(times, np.nan), n)
    y = np.hstack([curves, np.full((n, 1), np.nan)]).ravel()
    return x, y


class EnsembleItems:
    """The curves of one kind (data or model) on one plot: the tokens as one item, the mean
    and the mean \u00b1 sd band."""

    def __init__(self, plot: pg.PlotItem, token_pen: QtGui.QPen, mean_pen: QtGui.QPen,
                 band: QtGui.QColor, name: str) -> None:
        self.tokens = pg.PlotDataItem(pen=token_pen, connect="finite", name=f"{name} tokens")
        self.mean = pg.PlotDataItem(pen=mean_pen, name=f"{name} mean", antialias=True)
        self._lo = pg.PlotCurveItem(pen=None)
        self._hi = pg.PlotCurveItem(pen=None)
        self.band = pg.FillBetweenItem(self._lo, self._hi, brush=band)
        for item in (self.tokens, self.band, self.mean):
            plot.addItem(item)
        self.band.setZValue(-5)
        #: while a target is dragged the tokens are drawn without antialiasing: of 200
        #: curves it is the dearer half of each step, and the eye follows the mean then
        self.dragging = False

    def show(self, times: np.ndarray, curves: np.ndarray, mean: np.ndarray,
             sd: np.ndarray) -> None:
        # PlotDataItem.setData takes no antialias: it hands its curve the item's options
        self.tokens.opts["antialias"] = not self.dragging
        self.tokens.setData(*joined(times, curves))
        self.mean.setData(times, mean, connect="finite")
        ok = np.isfinite(mean) & np.isfinite(sd)
        self._lo.setData(times[ok], (mean - sd)[ok])
        self._hi.setData(times[ok], (mean + sd)[ok])

    def set_visible(self, tokens: bool, bands: bool) -> None:
        self.tokens.setVisible(tokens)
        self.mean.setVisible(bands)
        self.band.setVisible(bands)


class ChannelTokens:
    """One channel's plot: data and model ensembles, the zero line and the target line."""

    def __init__(self, plot: pg.PlotItem, channel: str,
                 kind: type[EnsembleItems] = EnsembleItems) -> None:
        self.plot, self.channel = plot, channel
        self.data = kind(plot, TOKEN_DATA_PEN, MEAN_DATA_PEN, DATA_BAND, "data")
        # the data do not change during a drag: drawn once into a pixmap, then copied
        self.data.tokens.curve.setCacheMode(
            QtWidgets.QGraphicsItem.CacheMode.DeviceCoordinateCache)
        self.model = kind(plot, TOKEN_MODEL_PEN, MEAN_MODEL_PEN, MODEL_BAND, "model")
        plot.addItem(pg.InfiniteLine(0.0, angle=90, pen=ZERO_PEN), ignoreBounds=True)
        self.target = pg.InfiniteLine(0.0, angle=0, movable=True, pen=TARGET_LINE_PEN,
                                      hoverPen=TARGET_HOVER_PEN)
        self.target.setZValue(40)
        plot.addItem(self.target, ignoreBounds=True)


class TokensView(QtWidgets.QWidget):
    """The tokens of the typed phoneme or sequence, per channel (see the module text)."""

    #: how each kind of curves is drawn
    ensemble: type[EnsembleItems] = EnsembleItems

    def __init__(self, doc: Document, parent: QtWidgets.QWidget | None = None) -> None:
        super().__init__(parent)
        self.setWindowTitle("Tokens")
        self.doc = doc
        self.tokens: TokenSet | None = None
        self.names: tuple[str, ...] = ()  # the query as preset names
        self.phoneme = ""  # the preset name of the central phone: its target is dragged
        self.plots: dict[str, ChannelTokens] = {}
        self._drag_old: tuple[str, str, float, float] | None = None
        #: during a drag of T: (channel, T at its start, the model then, its change per mm)
        self._fast: tuple[str, float, np.ndarray, np.ndarray] | None = None
        self._drawn_from: tuple = ()  # the recordings the tokens were found in
        self._build()
        doc.changed.connect(self.on_changed)
        doc.recordingsChanged.connect(self._on_recordings)
        doc.lockChanged.connect(self._on_lock)

    # -- construction -----------------------------------------------------------------------
    def _build(self) -> None:
        self.query = QtWidgets.QComboBox()
        self.query.setEditable(True)
        self.query.setInsertPolicy(QtWidgets.QComboBox.InsertPolicy.NoInsert)
        self.query.setMinimumWidth(140)
        self.query.setToolTip("a phoneme (B) or a sequence of phones (AA B AA); the "
                              "central phone's target is the one shown and dragged")
        self.query.lineEdit().returnPressed.connect(self.refresh)
        self.query.activated.connect(lambda _i: self.refresh())
        self.align = QtWidgets.QComboBox()
        for a in ALIGNMENTS:
            self.align.addItem(ALIGNMENT_TITLES[a], a)
        self.align.setCurrentIndex(ALIGNMENTS.index("centre"))
        self.align.setToolTip("where each token is put at 0: its central phone's start or "
                              "centre, or a landmark of its gesture found in the data of "
                              "each channel (a token without that landmark is left out there)")
        self.align.currentIndexChanged.connect(lambda _i: self.refresh())
        self.before = self._ms_box(DEFAULT_BEFORE, "window before the alignment point")
        self.after = self._ms_box(DEFAULT_AFTER, "window after the alignment point")
        self.show_tokens = QtWidgets.QCheckBox("Tokens")
        self.show_bands = QtWidgets.QCheckBox("Mean \u00b1 sd")
        for box in (self.show_tokens, self.show_bands):
            box.setChecked(True)
            box.toggled.connect(self._apply_visibility)
        self.share = QtWidgets.QSpinBox()
        self.share.setRange(5, 95)
        self.share.setSingleStep(5)
        self.share.setValue(20)
        self.share.setSuffix(" %")
        self.share.setToolTip("share of peak velocity at which a gesture's onset and offset "
                              "are found (for the landmark alignments and the measurements)")
        self.share.editingFinished.connect(self.refresh)
        self.export_button = QtWidgets.QPushButton("Export Measurements\u2026")
        self.export_button.setToolTip("the landmarks, durations, displacements and peak "
                                      "velocities of these tokens on every channel, data and "
                                      "model, as a CSV (the file coartic measure writes)")
        self.export_button.clicked.connect(self.export_dialog)
        self.status = QtWidgets.QLabel()
        self.status.setWordWrap(True)
        key = QtWidgets.QLabel(KEY_HTML)
        key.setStyleSheet("font-size: 9pt")
        bar = QtWidgets.QHBoxLayout()
        for w in (QtWidgets.QLabel("Phones:"), self.query, QtWidgets.QLabel("aligned at"),
                  self.align, QtWidgets.QLabel("window (ms):"), self.before, self.after,
                  QtWidgets.QLabel("share:"), self.share, self.show_tokens, self.show_bands,
                  self.export_button):
            bar.addWidget(w)
        bar.addStretch(1)
        self.graphics = pg.GraphicsLayoutWidget()
        self.graphics.setBackground(BACKGROUND)
        # a drag step dirties the target line, the model's tokens, mean and band: repainted
        # as the one rectangle around them, not clipped to their union (the raster engine
        # strokes the 200 antialiased token curves through a many-piece clip five times
        # slower)
        self.graphics.setViewportUpdateMode(
            QtWidgets.QGraphicsView.ViewportUpdateMode.BoundingRectViewportUpdate)
        lay = QtWidgets.QVBoxLayout(self)
        lay.addLayout(bar)
        lay.addWidget(key)
        lay.addWidget(self.status)
        lay.addWidget(self.graphics, 1)
        self.resize(900, 760)
        self.fill_phonemes()

    def _ms_box(self, seconds: float, tip: str) -> QtWidgets.QSpinBox:
        box = QtWidgets.QSpinBox()
        box.setRange(0, 2000)
        box.setSingleStep(10)
        box.setValue(int(round(seconds * 1000)))
        box.setToolTip(tip)
        box.editingFinished.connect(self.refresh)
        return box

    def fill_phonemes(self) -> None:
        """Offer the session's phonemes, most frequent first (the typed text is kept)."""
        text = self.query.currentText()
        self.query.blockSignals(True)
        self.query.clear()
        self.query.addItems(session_phonemes(self.doc.preset, self.doc.recordings))
        self.query.setEditText(text)
        self.query.blockSignals(False)

    # -- the tokens -------------------------------------------------------------------------
    def set_query(self, text: str, align: str | None = None) -> None:
        """Show the tokens of ``text`` (aligned at ``align`` if given)."""
        if align is not None:
            self.align.blockSignals(True)
            self.align.setCurrentIndex(max(self.align.findData(align), 0))
            self.align.blockSignals(False)
        self.query.setEditText(text)
        self.refresh()

    def refresh(self) -> None:
        """Find the tokens of the typed query and draw them; a bad query is reported on the
        status line and what was shown stays."""
        if not shiboken6.isValid(self.graphics):
            return  # the window is going away
        doc = self.doc
        pairs = [(ref.id, rec) for ref, rec in doc.pairs]
        recs = [rec for _, rec in pairs]
        try:
            names = check_query(doc.preset, recs, self.query.currentText())
            tokens = TokenSet(find_tokens(doc.preset, pairs, names), recs,
                              align=self.align.currentData(),
                              before=self.before.value() / 1000,
                              after=self.after.value() / 1000,
                              share=self.share.value() / 100, from_rest=True)
        except UserError as exc:
            self.status.setText(f"<span style='color:#b00000'>{html.escape(str(exc))}</span>")
            return
        self.tokens = tokens
        self._drawn_from = self._recordings_key()
        self.names = names
        self.phoneme = names[(len(names) - 1) // 2]
        n_recs = len({t.index for t in tokens.tokens})
        self.status.setText(f"{len(tokens)} token{'s' * (len(tokens) != 1)} of "
                            f"{' '.join(names)} in {n_recs} recording{'s' * (n_recs != 1)}; "
                            f"mm from each recording's rest. Drag the dashed line to move the "
                            f"target T of {self.phoneme}.")
        self._build_plots([ch for ch in channels_of(recs, list(CHANNELS))])
        for ch in self.plots:
            self._draw(ch, data=True)
            self.plots[ch].plot.enableAutoRange()
        lacking = [f"{ch} {int(np.isfinite(tokens.anchors(ch)).sum())}" for ch in self.plots
                   if not np.isfinite(tokens.anchors(ch)).all()]
        if lacking:
            self.status.setText(self.status.text() + html.escape(
                f" Tokens with the {ALIGNMENT_TITLES[tokens.align]} found: "
                f"{', '.join(lacking)} (all {len(tokens)} on the other channels)."))

    def _build_plots(self, channels: Sequence[str]) -> None:
        """One plot per channel (kept while the channels stay the same), the time axis
        named after the alignment."""
        if list(self.plots) != list(channels):
            self._make_plots(channels)
        if channels:
            align = ALIGNMENT_TITLES[self.align.currentData()]
            plot = self.plots[channels[-1]].plot
            plot.setLabel("bottom", f"time from the {align}", units="s")

    def _make_plots(self, channels: Sequence[str]) -> None:
        self.graphics.clear()
        self.plots = {}
        first: pg.PlotItem | None = None
        for row, ch in enumerate(channels):
            plot = self.graphics.addPlot(row=row, col=0)
            plot.setLabel("left", ch, units="mm")
            plot.showGrid(x=True, y=True, alpha=0.15)
            plot.setMenuEnabled(False)
            if first is None:
                first = plot
            else:
                plot.setXLink(first)
            ct = ChannelTokens(plot, ch, self.ensemble)
            ct.target.setMovable(not self.doc.locked)
            ct.target.sigPositionChanged.connect(lambda _l, c=ch: self._on_target_moved(c))
            ct.target.sigPositionChangeFinished.connect(
                lambda _l, c=ch: self._on_target_released(c))
            self.plots[ch] = ct
        for ch in channels[:-1]:
            self.plots[ch].plot.getAxis("bottom").setStyle(showValues=False)
        self._apply_visibility()

    def _draw(self, channel: str, data: bool = False) -> None:
        """Redraw ``channel``'s model curves (and its data with ``data``) and its target."""
        ct, ts = self.plots[channel], self.tokens
        if ts is None:
            return
        fast = self._fast
        if fast is not None and fast[0] == channel:  # a drag of T: the model is linear in it
            moved = self.doc.value(self.phoneme, channel, "T") - fast[1]
            c = ts.with_model(channel, fast[2] + moved * fast[3])
        else:
            c = ts.curves(self.doc.preset, channel)
        if data:
            ct.data.show(c.times, c.data, c.data_band.mean, c.data_band.sd)
        ct.model.show(c.times, c.model, c.model_band.mean, c.model_band.sd)
        self._place_target(channel)

    def _place_target(self, channel: str) -> None:
        ct = self.plots[channel]
        ct.target.setVisible(True)
        if self._drag_old is not None and self._drag_old[1] == channel:
            return  # the line stays under the mouse
        y = self.target_value(channel)
        ct.target.blockSignals(True)
        ct.target.setValue(y)
        ct.target.blockSignals(False)

    def target_value(self, channel: str) -> float:
        """Where the target line of ``channel`` is drawn: T with the speaker profile."""
        prof = self.doc.preset.speaker_channel(channel)
        return float(prof.apply(np.asarray(self.doc.value(self.phoneme, channel, "T"))))

    def _apply_visibility(self) -> None:
        tokens, bands = self.show_tokens.isChecked(), self.show_bands.isChecked()
        for ct in self.plots.values():
            ct.data.set_visible(tokens, bands)
            ct.model.set_visible(tokens, bands)

    # -- measurements ---------------------------------------------------------------------
    def export_dialog(self) -> None:
        """Ask where, then :meth:`export_measurements` there."""
        if self.tokens is None:
            self.status.setText("Type a phoneme first: there are no tokens to measure.")
            return
        path, _ = QtWidgets.QFileDialog.getSaveFileName(
            self, "Export Measurements", f"measurements_{'_'.join(self.names)}.csv",
            "CSV (*.csv)")
        if path:
            self.export_measurements(path)

    def export_measurements(self, path: str) -> bool:
        """Write the shown tokens' measurements on every channel shown (as ``coartic measure``
        does); a file that cannot be written is reported on the status line."""
        ts = self.tokens
        if ts is None:
            return False
        pairs = [(ref.id, rec) for ref, rec in self.doc.pairs]
        try:
            rows = token_rows(self.doc.preset, pairs, ts.tokens, list(self.plots),
                              " ".join(self.names), ts.share)
            write_csv(path, rows)
        except UserError as exc:
            self.status.setText(f"<span style='color:#b00000'>Measurements not written: "
                                f"{html.escape(str(exc))}</span>")
            return False
        self.status.setText(html.escape(f"Wrote {len(rows)} rows of measurements to {path}."))
        return True

    # -- the document ----------------------------------------------------------------------
    def on_changed(self, phoneme: str, channel: str) -> None:  # noqa: ARG002 (any phoneme)
        """A value changed: the model curves of that channel (all on ALL) follow."""
        if self.tokens is None:
            return
        for ch in list(self.plots) if channel == ALL else [channel]:
            if ch in self.plots:
                self._draw(ch)

    def _on_recordings(self) -> None:
        """Other recordings (one added or removed, another session): the tokens are found
        again; if the query no longer has any, nothing of the old ones stays drawn."""
        key = self._recordings_key()
        if key == self._drawn_from:
            return  # the current recording or the overlays changed: not the tokens
        self.fill_phonemes()
        if self.tokens is not None:
            self.tokens = None
            empty = np.zeros((0, 0))
            for ct in self.plots.values():
                for kind in (ct.data, ct.model):
                    kind.show(np.zeros(0), empty, np.zeros(0), np.zeros(0))
                ct.target.setVisible(False)  # no target to drag until tokens are found
            self.refresh()

    def _recordings_key(self) -> tuple:
        return tuple((ref.id, id(rec)) for ref, rec in self.doc.pairs)

    def _on_lock(self, locked: bool) -> None:
        for ct in self.plots.values():
            ct.target.setMovable(not locked)

    # -- dragging the target ---------------------------------------------------------------
    def _on_target_moved(self, channel: str) -> None:
        """The line was dragged: the target follows live (no undo step yet)."""
        d, ph = self.doc, self.phoneme
        if d.locked or not ph or self.tokens is None:
            return
        prof = d.preset.speaker_channel(channel)
        y = self.plots[channel].target.value()
        T = clamp_magnitude("T", float((y - prof.offset_mm) / prof.gain))
        if self._drag_old is None:
            self._drag_old = (ph, channel, d.value(ph, channel, "T"),
                              d.value(ph, channel, "dt"))
            if self.tokens is not None:
                self._fast = (channel, self._drag_old[2],
                              *self.tokens.target_response(d.preset, ph, channel))
            self.plots[channel].plot.disableAutoRange()  # the values hold still under the mouse
            self.plots[channel].model.dragging = True
            d.select(ph, channel)
        d.apply_params(ph, channel, {"T": T})

    def _on_target_released(self, channel: str) -> None:
        """The drag ended: one undo step from where it started."""
        if self._drag_old is None:
            return
        ph, ch, T0, dt0 = self._drag_old
        self._drag_old = None
        self._fast = None
        self.plots[channel].plot.enableAutoRange()
        self.plots[channel].model.dragging = False
        d = self.doc
        new = (d.value(ph, ch, "T"), d.value(ph, ch, "dt"))
        if new != (T0, dt0):
            d.undo_stack.push(MoveTarget(d, ph, ch, (T0, dt0), new))
        self._draw(channel)  # the model evaluated again, as after any other change


def open_tokens_view(window: QtWidgets.QWidget, doc: Document,
                     query: str | None = None) -> TokensView:
    """The window's tokens view (made once, then raised), on ``query`` if given, else on the
    selected phoneme the first time."""
    view = getattr(window, "tokens_view", None)
    if view is None:
        view = TokensView(doc, window)
        view.setWindowFlag(QtCore.Qt.WindowType.Window)
        window.tokens_view = view
        query = query or doc.phoneme
    if query:
        view.set_query(query)
    view.show()
    view.raise_()
    view.activateWindow()
    return view


def offer_tokens_of_phoneme(widget: QtWidgets.QWidget, window: QtWidgets.QWidget,
                            doc: Document) -> None:
    """A right-click on ``widget`` (the Parameters panel's phoneme box) offers *Compare
    Tokens of* the selected phoneme."""
    widget.setContextMenuPolicy(QtCore.Qt.ContextMenuPolicy.CustomContextMenu)

    def show(pos: QtCore.QPoint) -> None:
        menu = QtWidgets.QMenu(widget)
        ph = doc.phoneme
        act = menu.addAction(f"Compare Tokens of {ph}\u2026" if ph else "Compare Tokens\u2026")
        act.triggered.connect(lambda: open_tokens_view(window, doc, ph or None))
        menu.aboutToHide.connect(menu.deleteLater)
        menu.popup(widget.mapToGlobal(pos))

    widget.customContextMenuRequested.connect(show)
