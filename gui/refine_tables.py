"""The tables of a refinement proposal: its errors before and after on the fit and the
validation parts (:func:`core.report.error_rows`), its warnings (:func:`core.report.warning_rows`)
and the whole text report in a dialog (:func:`core.report.fit_report`)."""

from __future__ import annotations

from typing import TYPE_CHECKING

from PySide6 import QtCore, QtGui, QtWidgets

from core import report
from core.metrics import ErrorStats

from .messages import fmt_mm

if TYPE_CHECKING:  # jax loads with core.refine: only when a refinement runs
    from core.refine import RefineResult

#: the proposal table's columns
PROPOSAL_COLUMNS = ["channel", "recording", "RMSE\nbefore", "RMSE\nafter", "MAE\nafter",
                    "r\nafter", "rest", "adapted", "part"]
#: the recording column's width (px): a long name is shortened in the middle (its tooltip
#: has it whole), so that the figures fit a side panel without scrolling sideways
RECORDING_PX = 120
#: the warnings table's columns
WARNING_COLUMNS = ["parameter", "what", "value", "bound"]

_RED = QtGui.QColor(170, 0, 0)
_VALIDATION_BG = QtGui.QColor(240, 244, 252)

_TABLE_TIP = ("error of the seed (the values before the refinement) and of the proposal on "
              "the fitted channels, in mm: on the frames the refinement fitted (part fit) and "
              "on those that judge it (part validation: recordings with the role validate, "
              "and what lies outside a fit span); per recording, and pooled over them "
              "(weighted by their frames, bold) when there are several. r: Pearson "
              "correlation of the proposal; rest: RMSE of doing nothing; adapted: RMSE after "
              "the best per-recording offset and gain. Red: the proposal is worse there.")


def _cells(row: report.ErrorRow) -> list[str]:
    b: ErrorStats | None = row.before
    a: ErrorStats | None = row.after
    return [row.channel, row.recording,
            fmt_mm(None if b is None else b.rmse_mm),
            fmt_mm(None if a is None else a.rmse_mm),
            fmt_mm(None if a is None else a.mae_mm), fmt_mm(None if a is None else a.corr),
            fmt_mm(None if a is None else a.baseline_rmse_mm),
            fmt_mm(None if a is None or a.adapted is None else a.adapted.rmse_mm), row.part]


def _table(columns: list[str], name: str) -> QtWidgets.QTableWidget:
    t = QtWidgets.QTableWidget(0, len(columns))
    t.setObjectName(name)
    t.setHorizontalHeaderLabels(columns)
    t.verticalHeader().setVisible(False)
    # rows as tall as their text: the side panel shows twice as many
    t.verticalHeader().setMinimumSectionSize(t.fontMetrics().height() + 4)
    t.verticalHeader().setDefaultSectionSize(t.fontMetrics().height() + 6)
    t.setEditTriggers(QtWidgets.QAbstractItemView.EditTrigger.NoEditTriggers)
    t.setWordWrap(False)
    t.setTextElideMode(QtCore.Qt.TextElideMode.ElideNone)
    t.horizontalHeader().setSectionResizeMode(
        QtWidgets.QHeaderView.ResizeMode.ResizeToContents)
    t.horizontalHeader().setStretchLastSection(True)
    return t


def proposal_table() -> QtWidgets.QTableWidget:
    t = _table(PROPOSAL_COLUMNS, "proposal_table")
    t.setToolTip(_TABLE_TIP)
    t.setMinimumHeight(90)
    t.setTextElideMode(QtCore.Qt.TextElideMode.ElideMiddle)
    header = t.horizontalHeader()
    header.setSectionResizeMode(1, QtWidgets.QHeaderView.ResizeMode.Interactive)
    header.resizeSection(1, RECORDING_PX)
    return t


def warnings_table() -> QtWidgets.QTableWidget:
    t = _table(WARNING_COLUMNS, "warnings_table")
    t.setSelectionBehavior(QtWidgets.QAbstractItemView.SelectionBehavior.SelectRows)
    t.setToolTip("what to look at in the proposal: parameters at a bound or trust edge, "
                 "strongly correlated pairs (the data cannot tell them apart), parameters "
                 "that did not move; click a row to select its phoneme and channel")
    t.setMinimumHeight(60)
    return t


def fill_proposal(t: QtWidgets.QTableWidget, result: RefineResult | None) -> None:
    """The proposal's error rows: per channel its fit rows, then its validation rows;
    validation rows (tinted) whose RMSE rose are red."""
    rows = [] if result is None else report.error_rows(result)
    t.setRowCount(len(rows))
    for r, row in enumerate(rows):
        validation = row.part == report.VALIDATION_PART
        for c, text in enumerate(_cells(row)):
            item = QtWidgets.QTableWidgetItem(text)
            if c == 1:
                item.setToolTip(row.recording if row.recording != report.POOLED else
                                "all recordings of this part, pooled (weighted by frames)")
            if row.recording == report.POOLED:
                f = item.font()
                f.setBold(True)
                item.setFont(f)
            if validation:
                item.setBackground(_VALIDATION_BG)
            if row.worse and (validation or c == 3):
                item.setForeground(_RED)
                item.setToolTip("the proposal is worse than the seed here")
            t.setItem(r, c, item)


def fill_warnings(t: QtWidgets.QTableWidget, result: RefineResult | None) -> None:
    rows = [] if result is None else report.warning_rows(result)
    t.setRowCount(len(rows))
    for r, w in enumerate(rows):
        for c, text in enumerate((w.parameter, w.what, w.text(w.value), w.text(w.bound))):
            item = QtWidgets.QTableWidgetItem(text)
            if c == 0:
                item.setData(QtCore.Qt.ItemDataRole.UserRole, w.parameter)
            t.setItem(r, c, item)


def warning_target(t: QtWidgets.QTableWidget, row: int) -> tuple[str, str] | None:
    """(phoneme, channel) of a warnings row (its parameter is ``phoneme/channel/name``)."""
    item = t.item(row, 0)
    if item is None:
        return None
    parts = str(item.data(QtCore.Qt.ItemDataRole.UserRole)).rsplit("/", 2)
    return (parts[0], parts[1]) if len(parts) == 3 else None


def details_dialog(parent: QtWidgets.QWidget, result: RefineResult, data: str = "raw"
                   ) -> QtWidgets.QDialog:
    """The proposal's whole report (:func:`core.report.fit_report`) in a non-modal dialog;
    ``data``: which data it compared with (``raw``, ``filtered 12 Hz, order 4``)."""
    dlg = QtWidgets.QDialog(parent)
    dlg.setObjectName("refinement_details")
    dlg.setWindowTitle("Refinement details")
    text = QtWidgets.QPlainTextEdit(report.fit_report(result, f"refinement (data {data})"))
    text.setReadOnly(True)
    text.setLineWrapMode(QtWidgets.QPlainTextEdit.LineWrapMode.NoWrap)
    text.setFont(QtGui.QFontDatabase.systemFont(QtGui.QFontDatabase.SystemFont.FixedFont))
    buttons = QtWidgets.QDialogButtonBox(QtWidgets.QDialogButtonBox.StandardButton.Close)
    buttons.rejected.connect(dlg.close)
    lay = QtWidgets.QVBoxLayout(dlg)
    lay.addWidget(text)
    lay.addWidget(buttons)
    dlg.resize(900, 520)
    dlg.show()
    return dlg
