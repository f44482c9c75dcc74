"""The Recordings table's model: one row a recording of the document, in the session's
order, with its name (ticked: overlaid), speaker (typed in the table, an undoable edit),
role, duration, RMSE and load warnings; a filter on name, speaker and role, and a sort by
any column (:class:`RecordingsFilter`).

The RMSE (mm, pooled over the frames of the fit channels, under the current values) is
computed when a row is shown and kept: a slider step does not recompute it; once the values
have stopped changing for :data:`RMSE_DELAY_MS` the shown rows are computed again. A change
of the recordings that keeps the rows (another selection, a role) only repaints them.
"""

from __future__ import annotations

import math
from typing import Any

from PySide6 import QtCore, QtGui, QtWidgets

from core import metrics
from core.preset import Preset
from core.recording import Recording
from core.recording_refs import VALIDATE, RecordingRef, takes_part
from core.samples_cache import SamplesCache

from .commands import SetRecordingSpeaker
from .curves import segments_of
from .document import Document
from .messages import fmt_mm, warnings_line

#: the columns: their names, as the header shows them (narrow: the panel is a side panel)
COLUMNS = ("name", "speaker", "role", "s", "RMSE", "warnings")
NAME, SPEAKER, ROLE, DURATION, RMSE, WARNINGS = range(len(COLUMNS))
#: the columns the filter box searches
FILTERED = (NAME, SPEAKER, ROLE)
#: the value a column sorts by
SORT_ROLE = QtCore.Qt.ItemDataRole.UserRole + 1
#: how long the values must rest before the RMSE column is computed again
RMSE_DELAY_MS = 300

_D = QtCore.Qt.ItemDataRole
_TIPS = {NAME: "the recording's file (ticked: overlaid on the selected one)",
         SPEAKER: "who speaks (double-click to type it; \u2013: a speaker of its own): the "
                  "recordings of one speaker share a rest, an offset and a profile",
         ROLE: "fit: the refinement fits it (fit N %: its first N %); validate: it only judges "
               "the refinement",
         DURATION: "the recording's duration (s)",
         RMSE: "RMSE (mm) of the current values on this recording, over the frames of the "
               "fit channels",
         WARNINGS: "what its loading noticed (hover the name for all of it)"}


def fit_rmse(preset: Preset, rec: Recording, channels: list[str],
             cache: SamplesCache | None = None) -> float:
    """The RMSE (mm) of ``preset`` on ``rec`` pooled over the frames of ``channels`` (NaN
    when it has none of them, or takes no part in fitting); the samples from ``cache`` when
    given."""
    if not takes_part(rec):
        return math.nan
    get = metrics.channel_samples if cache is None else cache.samples
    stats = [metrics.channel_errors(s.observed, s.predicted) for ch in channels
             if (s := get(preset, rec, ch)) is not None]
    pooled = metrics.pooled_errors(stats)
    return math.nan if pooled is None else pooled.rmse_mm


class RecordingsModel(QtCore.QAbstractTableModel):
    """The document's recordings as table rows (source rows are document indexes)."""

    def __init__(self, doc: Document, parent: QtCore.QObject | None = None) -> None:
        super().__init__(parent)
        self.doc = doc
        self.pairs: list[tuple[RecordingRef, Recording]] = list(doc.pairs)
        self._rmse: dict[tuple[str, int], float] = {}
        #: how many RMSE figures were computed (a slider step must add none)
        self.computed = 0
        self._warning_icon = QtWidgets.QApplication.style().standardIcon(
            QtWidgets.QStyle.StandardPixmap.SP_MessageBoxWarning)
        self.rmse_timer = QtCore.QTimer(self)
        self.rmse_timer.setSingleShot(True)
        self.rmse_timer.setInterval(RMSE_DELAY_MS)
        self.rmse_timer.timeout.connect(self.recompute)
        doc.changed.connect(lambda *_: self.rmse_timer.start())
        doc.settingsChanged.connect(self.rmse_timer.start)  # other fit channels

    # -- the rows ------------------------------------------------------------------------
    def refresh(self) -> None:
        """Follow the document: the same rows repaint, other rows reset the table."""
        pairs = list(self.doc.pairs)
        if [r.id for r, _ in pairs] == [r.id for r, _ in self.pairs]:
            self.pairs = pairs
            if pairs:
                self.dataChanged.emit(self.index(0, 0),
                                      self.index(len(pairs) - 1, len(COLUMNS) - 1))
            return
        self.beginResetModel()
        self.pairs = pairs
        keep = {(r.id, id(rec)) for r, rec in pairs}
        self._rmse = {k: v for k, v in self._rmse.items() if k in keep}
        self.endResetModel()

    def recompute(self) -> None:
        """The values have rested: forget the RMSE figures; the shown rows ask again."""
        self._rmse.clear()
        if self.pairs:
            self.dataChanged.emit(self.index(0, RMSE), self.index(len(self.pairs) - 1, RMSE),
                                  [_D.DisplayRole, SORT_ROLE])

    def rmse(self, row: int) -> float:
        """The row's RMSE (computed once, until the values change)."""
        ref, rec = self.pairs[row]
        key = (ref.id, id(rec))
        if key not in self._rmse:
            self._rmse[key] = fit_rmse(self.doc.preset, rec, self.doc.fit_channels(),
                                      self.doc.samples)
            self.computed += 1
        return self._rmse[key]

    # -- Qt's model interface ------------------------------------------------------------
    def rowCount(self, parent: QtCore.QModelIndex = QtCore.QModelIndex()) -> int:  # noqa: B008,N802
        return 0 if parent.isValid() else len(self.pairs)

    def columnCount(self, parent: QtCore.QModelIndex = QtCore.QModelIndex()) -> int:  # noqa: B008,N802
        return 0 if parent.isValid() else len(COLUMNS)

    def headerData(self, section: int, orientation: QtCore.Qt.Orientation,  # noqa: N802
                   role: int = _D.DisplayRole) -> Any:
        if orientation != QtCore.Qt.Orientation.Horizontal:
            return None
        if role == _D.DisplayRole:
            return COLUMNS[section]
        if role == _D.ToolTipRole:
            return _TIPS.get(section)
        return None

    def flags(self, index: QtCore.QModelIndex) -> QtCore.Qt.ItemFlag:
        f = super().flags(index)
        if index.column() == NAME:
            f |= QtCore.Qt.ItemFlag.ItemIsUserCheckable
        if index.column() == SPEAKER and not self.doc.locked:
            f |= QtCore.Qt.ItemFlag.ItemIsEditable
        return f

    def data(self, index: QtCore.QModelIndex, role: int = _D.DisplayRole) -> Any:
        if not index.isValid() or index.row() >= len(self.pairs):
            return None
        row, col = index.row(), index.column()
        ref, rec = self.pairs[row]
        if role in (_D.DisplayRole, _D.EditRole):
            return self.text(row, col, edit=role == _D.EditRole)
        if role == SORT_ROLE:
            if col == DURATION:
                return float(rec.duration)
            if col == RMSE:
                v = self.rmse(row)
                return math.inf if math.isnan(v) else v
            return self.text(row, col).casefold()
        if role == _D.ToolTipRole:
            return _TIPS.get(col) if col in (SPEAKER, RMSE) else tooltip(ref, rec)
        if role == _D.CheckStateRole and col == NAME:
            return (QtCore.Qt.CheckState.Checked if row in self.doc.overlays
                    else QtCore.Qt.CheckState.Unchecked)
        if role == _D.DecorationRole and col == NAME and rec.warnings:
            return self._warning_icon
        if role == _D.ForegroundRole and col == SPEAKER and not ref.speaker:
            return QtGui.QBrush(QtGui.QColor("#888888"))
        return None

    def text(self, row: int, col: int, edit: bool = False) -> str:
        """What a cell shows (``edit``: what its editor starts from)."""
        ref, rec = self.pairs[row]
        if col == NAME:
            return rec.path.name
        if col == SPEAKER:
            return ref.speaker or ("" if edit else "\u2013")
        if col == ROLE:
            return role_cell(ref, rec)
        if col == DURATION:
            return f"{rec.duration:.2f}"
        if col == RMSE:
            return fmt_mm(self.rmse(row))
        return f"\u26a0 {warnings_line(rec.warnings, 48, 'hover')}" if rec.warnings else ""

    def setData(self, index: QtCore.QModelIndex, value: Any,  # noqa: N802
                role: int = _D.EditRole) -> bool:
        if not index.isValid():
            return False
        row, col = index.row(), index.column()
        if col == NAME and role == _D.CheckStateRole:
            on = QtCore.Qt.CheckState(value) == QtCore.Qt.CheckState.Checked
            self.doc.set_overlay(row, on)
            return True
        if col == SPEAKER and role == _D.EditRole and not self.doc.locked:
            ref = self.pairs[row][0]
            speaker = " ".join(str(value).split())[:200] or None
            if speaker != ref.speaker:
                shown = speaker if speaker is not None else "a speaker of its own"
                self.doc.undo_stack.push(SetRecordingSpeaker(
                    self.doc, row, speaker, f"speaker of {ref.id}: {shown}"))
            return True
        return False


class RecordingsFilter(QtCore.QSortFilterProxyModel):
    """The rows whose name, speaker or role holds the filter text (any case), sorted by the
    value of a column (numbers as numbers)."""

    def __init__(self, parent: QtCore.QObject | None = None) -> None:
        super().__init__(parent)
        self.setSortRole(SORT_ROLE)
        self._needle = ""

    def set_text(self, text: str) -> None:
        self.beginFilterChange()
        self._needle = text.strip().casefold()
        self.endFilterChange()

    def filterAcceptsRow(self, row: int, parent: QtCore.QModelIndex) -> bool:  # noqa: N802
        if not self._needle:
            return True
        model = self.sourceModel()
        return any(self._needle in model.text(row, col).casefold() for col in FILTERED)


def fit_span(rec: Recording, percent: int) -> tuple[float, float] | None:
    """The fit span of the first ``percent`` % of a recording (None for all of it)."""
    if percent >= 100:
        return None
    t0, t1 = float(rec.times[0]), float(rec.times[-1])
    return (t0, t0 + (t1 - t0) * percent / 100)


def span_percent(ref: RecordingRef, rec: Recording) -> int:
    """The share of a recording its fit span covers, in % (100 without a span)."""
    if ref.fit_span is None:
        return 100
    t0, t1 = float(rec.times[0]), float(rec.times[-1])
    return round(100 * (ref.fit_span[1] - t0) / (t1 - t0)) if t1 > t0 else 100


def no_part(rec: Recording) -> str:
    """Why a recording takes no part in fitting ("" when it does)."""
    if not rec.phones:
        return "no phones"
    return "" if takes_part(rec) else "no data"


def role_text(ref: RecordingRef, rec: Recording) -> str:
    if not rec.phones:
        return ("no phone labels: the model has nothing to place, so the refinement neither "
                "fits nor validates on it (it is shown, and its words if it has any)")
    if not takes_part(rec):
        return ("no recorded data (synthesised from phones): the refinement neither fits nor "
                "validates on it; its model curves are shown and tuned like any other's")
    if ref.role == VALIDATE:
        return "validates the refinement (not fitted)"
    if ref.fit_span is None:
        return "fitted by the refinement"
    return (f"fitted from {ref.fit_span[0]:.2f} to {ref.fit_span[1]:.2f} s; the rest "
            "validates")


def tooltip(ref: RecordingRef, rec: Recording) -> str:
    """A recording's file, format, rate, duration, phones, channels, role and warnings."""
    tip = (f"{rec.path}\n{rec.format}, {rec.rate:g} Hz, {rec.duration:.2f} s, "
           f"{len(segments_of(rec))} phones; channels {', '.join(rec.channels)}\n"
           f"{role_text(ref, rec)}")
    if rec.warnings:
        tip += "\n\nWhen it was loaded:\n" + "\n".join(f"\u2022 {w}" for w in rec.warnings)
    return tip


def role_cell(ref: RecordingRef, rec: Recording) -> str:
    """The role column: ``fit``, ``fit 60 %``, ``validate``, or ``none`` (no phones or no
    data: only shown; the tooltip says which), as the role box says."""
    if no_part(rec):
        return "none"
    if ref.role == VALIDATE or ref.fit_span is None:
        return ref.role
    return f"fit {span_percent(ref, rec)} %"
