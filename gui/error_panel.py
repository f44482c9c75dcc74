"""The live error of the model: on the selected recording, per channel (:class:`ErrorTable`),
and on the session's fit and validation parts side by side (:class:`PartsTable`)."""

from __future__ import annotations

import math

from PySide6 import QtCore, QtWidgets

from core import metrics
from core.conditioning import data_text
from core.metrics import ErrorStats
from core.params import CHANNELS
from core.preset import Preset
from core.recording import Recording
from core.samples_cache import SamplesCache
from core.session import fit_and_validation

from .curves import channels_of
from .document import ALL, Document
from .messages import fmt_mm
from .plots import PlotStack


class ErrorTable(QtWidgets.QTableWidget):
    """RMSE, MAE and frames per channel, updated with every change (only the changed
    channel's row when one channel changed)."""

    def __init__(self, doc: Document, plots: PlotStack,
                 parent: QtWidgets.QWidget | None = None) -> None:
        super().__init__(0, 4, parent)
        self.doc, self.plots = doc, plots
        self.setObjectName("error_table")
        self.verticalHeader().setDefaultSectionSize(self.fontMetrics().height() + 8)
        self.setHorizontalHeaderLabels(["channel", "RMSE mm", "MAE mm", "frames"])
        self.verticalHeader().setVisible(False)
        self.setEditTriggers(QtWidgets.QAbstractItemView.EditTrigger.NoEditTriggers)
        self.horizontalHeader().setSectionResizeMode(QtWidgets.QHeaderView.ResizeMode.Stretch)
        self.setToolTip("error of the model (F + rest) against the selected recording, per "
                        "channel, updated with every change")
        # connected after the plots: their curves are already redrawn when these run
        doc.changed.connect(self._on_changed)
        doc.recordingsChanged.connect(self.refresh)
        self.refresh()

    def _on_changed(self, _phoneme: str, channel: str) -> None:
        self.refresh(None if channel == ALL else channel)

    def refresh(self, channel: str | None = None) -> None:
        d = self.doc
        chans = d.channels()
        if self.rowCount() != len(chans) or channel is None:
            self.setRowCount(len(chans))
            for r, ch in enumerate(chans):
                self.setItem(r, 0, QtWidgets.QTableWidgetItem(ch))
                for c in (1, 2, 3):
                    self.setItem(r, c, QtWidgets.QTableWidgetItem(""))
        if d.recording is None:
            return
        for r, ch in enumerate(chans):
            if channel is not None and ch != channel:
                continue
            rmse, mae, n = self.channel_error(ch)
            self.item(r, 1).setText(fmt_mm(rmse))
            self.item(r, 2).setText(fmt_mm(mae))
            self.item(r, 3).setText(str(n))

    def channel_error(self, channel: str) -> tuple[float, float, int]:
        """Live error of a channel on the selected recording: (rmse_mm, mae_mm, n)."""
        cp = self.plots.plots.get(channel)
        if cp is not None and cp.curves is not None and cp.curves.observed is not None:
            e = metrics.channel_errors(cp.curves.observed, cp.curves.model)
            return e.rmse_mm, e.mae_mm, e.n
        rec = self.doc.recording
        if rec is None or channel not in rec.channels:
            return math.nan, math.nan, 0
        e = metrics.recording_errors(self.doc.preset, rec, [channel])[channel]
        return e.rmse_mm, e.mae_mm, e.n


#: the figures the fit/validation table shows for each part: (header, figure of ErrorStats)
_FIGURES = (("RMSE", lambda e: e.rmse_mm), ("r", lambda e: e.corr),
            ("rest", lambda e: e.baseline_rmse_mm),
            ("adapt", lambda e: math.nan if e.adapted is None else e.adapted.rmse_mm))


def part_figures(preset: Preset, parts: list[tuple[str, Recording]], channel: str,
                 cache: SamplesCache | None = None) -> ErrorStats | None:
    """The figures of ``preset`` on one channel pooled over the frames of ``parts`` (None
    when no part has the channel); the samples from ``cache`` when given."""
    recs = [rec for _, rec in parts]
    found = ([metrics.channel_samples(preset, rec, channel) for rec in recs] if cache is None
             else cache.samples_of(preset, recs, channel))
    samples = [s for s in found if s is not None]
    return metrics.pooled_figures(samples) if samples else None


class PartsTable(QtWidgets.QTableWidget):
    """Per channel, the current values on the fit parts and on the validation parts side by
    side (see :func:`core.session.fit_and_validation`): RMSE, Pearson r, the RMSE of the
    rest baseline (doing nothing) and the RMSE after a per-recording offset and gain."""

    def __init__(self, doc: Document, parent: QtWidgets.QWidget | None = None) -> None:
        super().__init__(0, 1 + 2 * len(_FIGURES), parent)
        self.doc = doc
        self.setObjectName("parts_table")
        self.setHorizontalHeaderLabels(
            ["ch"] + [f"{name}\n{part}" for name, _ in _FIGURES for part in ("fit", "val")])
        self.verticalHeader().setVisible(False)
        self.setEditTriggers(QtWidgets.QAbstractItemView.EditTrigger.NoEditTriggers)
        header = self.horizontalHeader()
        header.setSectionResizeMode(QtWidgets.QHeaderView.ResizeMode.Stretch)
        header.setMinimumSectionSize(30)
        f = self.font()
        f.setPointSizeF(f.pointSizeF() * 0.85)
        self.setFont(f)
        header.setFont(f)
        self.verticalHeader().setDefaultSectionSize(self.fontMetrics().height() + 4)
        self.setToolTip("the current values on the parts the refinement fits (fit) and on "
                        "those that judge it (val: recordings with the role validate, and "
                        "what lies outside a fit span), pooled over their frames; rest: the "
                        "error of doing nothing (the rest position); adapt: after the best "
                        "offset and gain (mm; r: Pearson correlation)")
        self._fit: list[tuple[str, Recording]] = []
        self._val: list[tuple[str, Recording]] = []
        self._stale: set[str] = set()
        self._timer = QtCore.QTimer(self)  # a slider drag redraws the plots first
        self._timer.setSingleShot(True)
        self._timer.setInterval(150)
        self._timer.timeout.connect(self._update)
        doc.changed.connect(self._on_changed)
        doc.recordingsChanged.connect(self._on_recordings)
        self._parts_key: tuple[object, ...] = ()  # the recordings the rows are for
        self._split_key: tuple[object, ...] | None = None  # those _fit and _val are of
        self._resplit = False  # the parts must be split again before the next update
        self.refresh()

    def _on_recordings(self) -> None:
        """Split and recompute only when the recordings or their roles changed (not the
        selection); after a short delay, as for a change of values, so that a change of
        both (a new speech rate) computes once."""
        if self._key() != self._parts_key:
            if not self.rowCount() or [k[0] for k in self._key()] != [
                    k[0] for k in self._parts_key]:  # other recordings: at once
                self.refresh()
                return
            self._parts_key = self._key()
            self._resplit = True
            self._timer.start()

    def _key(self) -> tuple[object, ...]:
        """The recordings (their session ids; the loaded recordings by identity: they are
        held by the key, so that no new one takes the id of one gone), their roles and fit
        spans."""
        return tuple((ref.id, id(rec), rec, ref.role, ref.fit_span)
                     for ref, rec in self.doc.pairs)

    def _on_changed(self, _phoneme: str, channel: str) -> None:
        self._stale |= set(self.doc.channels()) if channel == ALL else {channel}
        self._timer.start()

    def _parts(self) -> tuple[list[tuple[str, Recording]], list[tuple[str, Recording]]]:
        """(fit parts, validation parts) of the recordings as they are now."""
        if self._key() != self._split_key:
            self._fit, self._val = fit_and_validation(self.doc.pairs)
            self._split_key = self._key()
        return self._fit, self._val

    def refresh(self) -> None:
        """Split the recordings into their parts again (roles and spans) and recompute."""
        self._parts_key = self._key()
        self._resplit = False
        fit, val = self._parts()
        chans = channels_of([rec for _, rec in fit + val], list(CHANNELS))
        self.setRowCount(len(chans))
        for r, ch in enumerate(chans):
            self.setItem(r, 0, QtWidgets.QTableWidgetItem(ch))
            for c in range(1, self.columnCount()):
                self.setItem(r, c, QtWidgets.QTableWidgetItem(""))
        self._stale = set(chans)
        self._update()
        # all the rows when there is room, two (and a scroll bar) when the window is low
        rows = self.verticalHeader().defaultSectionSize()
        frame = self.horizontalHeader().sizeHint().height() + 2 * self.frameWidth() + 2
        self.setMaximumHeight(frame + rows * max(len(chans), 1))
        self.setMinimumHeight(frame + rows * min(max(len(chans), 1), 2))

    def figures(self, channel: str) -> tuple[ErrorStats | None, ErrorStats | None]:
        """(fit, validation) figures of the current values on ``channel``."""
        preset = self.doc.preset
        fit, val = self._parts()
        return (part_figures(preset, fit, channel, self.doc.samples),
                part_figures(preset, val, channel, self.doc.samples))

    def _update(self) -> None:
        if self._resplit:
            self.refresh()  # which comes back here
            return
        for r in range(self.rowCount()):
            ch = self.item(r, 0).text()
            if ch not in self._stale:
                continue
            for k, e in enumerate(self.figures(ch)):
                for f, (_, get) in enumerate(_FIGURES):
                    v = None if e is None else get(e)
                    self.item(r, 1 + 2 * f + k).setText(fmt_mm(v))
        self._stale.clear()


class ErrorPanel(QtWidgets.QWidget):
    """The live error on the selected recording, and the fit and validation figures."""

    def __init__(self, doc: Document, plots: PlotStack,
                 parent: QtWidgets.QWidget | None = None) -> None:
        super().__init__(parent)
        self.table = ErrorTable(doc, plots)
        self.parts = PartsTable(doc)
        lay = QtWidgets.QVBoxLayout(self)
        lay.setContentsMargins(0, 0, 0, 0)
        self.setMinimumWidth(300)
        #: which data the figures compare with: "Data: raw", "Data: filtered 12 Hz, order 4"
        self.data_label = QtWidgets.QLabel()
        self.data_label.setObjectName("error_data")
        doc.recordingsChanged.connect(lambda: self.data_label.setText(
            f"Data: {data_text(doc.session.lowpass)}"))
        self.data_label.setText(f"Data: {data_text(doc.session.lowpass)}")
        lay.addWidget(self.data_label)
        lay.addWidget(self.table, 1)
        lay.addWidget(QtWidgets.QLabel("Fit and validation parts (pooled):"))
        lay.addWidget(self.parts, 1)
