"""The live error of the model against the selected recording, per channel."""

from __future__ import annotations

import math

from PySide6 import QtWidgets

from core import metrics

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
