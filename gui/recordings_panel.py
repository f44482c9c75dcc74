"""The Recordings panel: the session's recordings as a table (the selected one, the
overlays, speakers, roles, durations, RMSE, warnings; filtered and sorted), the selected
recording's role, fit span and speech rate, and the phone at which overlays are aligned."""

from __future__ import annotations

from PySide6 import QtCore, QtGui, QtWidgets

from core.recording import MAX_SPEECH_RATE, Recording, check_speech_rate, speech_rate
from core.recording_refs import takes_part
from core.session import FIT, ROLES

from .commands import RemoveRecording, SetRecordingRate, SetRecordingRef
from .curves import segments_of
from .document import Document
from .recordings_model import (
    DURATION,
    NAME,
    RMSE,
    ROLE,
    SPEAKER,
    WARNINGS,
    RecordingsFilter,
    RecordingsModel,
    fit_span,
    no_part,
    role_text,
    span_percent,
)

_ROLE_TIP = ("fit: the refinement fits this recording (or the part of it set on the right); "
             "validate: it only judges the refinement")


class RecordingsPanel(QtWidgets.QWidget):
    """Select a recording to tune on; tick others to overlay them; type speakers; filter
    and sort the table (:mod:`gui.recordings_model`)."""

    #: the user asked to add recording files (the window's files open the dialog)
    addRequested = QtCore.Signal()

    def __init__(self, doc: Document, parent: QtWidgets.QWidget | None = None) -> None:
        super().__init__(parent)
        self.doc = doc
        self.model = RecordingsModel(doc, self)
        self.proxy = RecordingsFilter(self)
        self.proxy.setSourceModel(self.model)
        self.filter = QtWidgets.QLineEdit()
        self.filter.setObjectName("recordings_filter")
        self.filter.setPlaceholderText("filter by name, speaker or role")
        self.filter.setClearButtonEnabled(True)
        self.filter.textChanged.connect(self._on_filter)
        self.table = self._table()
        self.align = QtWidgets.QComboBox()
        self.align.setObjectName("align_combo")
        self.align.setToolTip("overlaid recordings are shifted in time so that this phone "
                              "starts at the same instant as in the selected recording")
        self.align.currentIndexChanged.connect(self._on_align)
        add = QtWidgets.QPushButton("Add\u2026")
        add.setToolTip("add recordings to the session (or drop files on the window)")
        add.clicked.connect(self.addRequested)
        remove = QtWidgets.QPushButton("Remove")
        remove.setToolTip("remove the selected recording from the session")
        remove.clicked.connect(self.remove_current)
        lay = QtWidgets.QVBoxLayout(self)
        lay.setContentsMargins(4, 4, 4, 4)
        lay.addWidget(self.filter)
        lay.addWidget(self.table, 1)
        row = QtWidgets.QHBoxLayout()
        row.addWidget(add)
        row.addWidget(remove)
        lay.addLayout(row)
        lay.addLayout(self._role_row())
        lay.addLayout(self._rate_row())
        align = QtWidgets.QHBoxLayout()  # one row: the panel fits a laptop's screen tabbed
        align.addWidget(QtWidgets.QLabel("Align overlays at:"))
        align.addWidget(self.align, 1)
        lay.addLayout(align)
        doc.recordingsChanged.connect(self.refresh)
        doc.lockChanged.connect(lambda _locked: (self._show_role(), self._show_rate()))
        doc.changed.connect(self._show_rate_hint)  # a new preset: maybe a new label map
        self.refresh()

    def _table(self) -> RecordingsTable:
        table = RecordingsTable()
        table.setObjectName("recordings_table")
        table.setModel(self.proxy)
        table.setSelectionBehavior(QtWidgets.QAbstractItemView.SelectionBehavior.SelectRows)
        table.setSelectionMode(QtWidgets.QAbstractItemView.SelectionMode.SingleSelection)
        table.setEditTriggers(QtWidgets.QAbstractItemView.EditTrigger.DoubleClicked
                              | QtWidgets.QAbstractItemView.EditTrigger.EditKeyPressed)
        table.setWordWrap(False)
        table.verticalHeader().setVisible(False)
        table.verticalHeader().setDefaultSectionSize(table.fontMetrics().height() + 6)
        header = table.horizontalHeader()
        header.setSortIndicator(-1, QtCore.Qt.SortOrder.AscendingOrder)  # the session's order
        header.setSortIndicatorShown(True)
        header.setSectionsClickable(True)
        header.sectionClicked.connect(self._on_header)
        header.setStretchLastSection(True)
        header.setSectionResizeMode(NAME, QtWidgets.QHeaderView.ResizeMode.Interactive)
        table.setTextElideMode(QtCore.Qt.TextElideMode.ElideMiddle)  # F01_B0…R01_N.mat
        table.fit_columns()
        table.setItemDelegateForColumn(WARNINGS, _ElideRight(table))
        table.setToolTip("Recordings of the session. Select one to tune on it; tick others to "
                         "overlay them (aligned at the phone chosen below); double-click a "
                         "speaker to type it; click a header to sort by it (again: the other "
                         "way, a third time: the session's order).")
        table.selectionModel().currentRowChanged.connect(self._on_row)
        return table

    def refresh(self) -> None:
        d = self.doc
        with QtCore.QSignalBlocker(self.table.selectionModel()):
            self.model.refresh()
        self._select_current()
        with QtCore.QSignalBlocker(self.align):
            self.align.clear()
            self.align.addItem("start of the recording", None)
            rec = d.recording
            if rec is not None:
                for k, s in enumerate(segments_of(rec)):
                    self.align.addItem(f"{k + 1}: {s.label}  ({s.start:.2f} s)", k)
            idx = self.align.findData(d.align_phone)
            self.align.setCurrentIndex(max(idx, 0))
        self._show_role()
        self._show_rate()

    def _select_current(self) -> None:
        """The document's current recording is the table's current row (none when the
        filter hides it)."""
        d, sel = self.doc, self.table.selectionModel()
        at = (self.proxy.mapFromSource(self.model.index(d.current, NAME))
              if d.recordings else QtCore.QModelIndex())
        if at == sel.currentIndex() and (not at.isValid() or sel.isRowSelected(at.row())):
            return
        with QtCore.QSignalBlocker(sel):
            if at.isValid():
                sel.setCurrentIndex(at, QtCore.QItemSelectionModel.SelectionFlag.ClearAndSelect
                                    | QtCore.QItemSelectionModel.SelectionFlag.Rows)
                self.table.scrollTo(at)
            else:
                sel.clear()
        self.table.viewport().update()

    def row_of(self, index: int) -> int:
        """The table row (as shown: filtered and sorted) of the document's recording
        ``index``; -1 when the filter hides it."""
        return self.proxy.mapFromSource(self.model.index(index, NAME)).row()

    def _on_row(self, current: QtCore.QModelIndex, _previous: QtCore.QModelIndex) -> None:
        if current.isValid():
            self.doc.set_current(self.proxy.mapToSource(current).row())

    def _on_filter(self, text: str) -> None:
        """Show the rows holding ``text``; when the selected recording is not among them,
        the first that is becomes the selected one (what the plots show, what Remove
        takes)."""
        # the current row may go: the document hears nothing of it while the rows change
        with QtCore.QSignalBlocker(self.table.selectionModel()):
            self.proxy.set_text(text)
        if self.doc.recordings and self.row_of(self.doc.current) < 0 \
                and self.proxy.rowCount():
            self.doc.set_current(self.proxy.mapToSource(self.proxy.index(0, NAME)).row())
        self._select_current()

    def _on_header(self, col: int) -> None:
        """Sort by a column: ascending, descending, then back to the session's order."""
        header = self.table.horizontalHeader()
        with QtCore.QSignalBlocker(self.table.selectionModel()):
            if self.proxy.sortColumn() == col and self.proxy.sortOrder() == \
                    QtCore.Qt.SortOrder.DescendingOrder:
                self.proxy.sort(-1)
                header.setSortIndicator(-1, QtCore.Qt.SortOrder.AscendingOrder)
            else:
                order = (QtCore.Qt.SortOrder.DescendingOrder if self.proxy.sortColumn() == col
                         else QtCore.Qt.SortOrder.AscendingOrder)
                self.proxy.sort(col, order)
                header.setSortIndicator(col, order)
        self._select_current()

    def _on_align(self, index: int) -> None:
        self.doc.set_align_phone(self.align.itemData(index))

    def remove_current(self) -> None:
        if self.doc.recording is not None:
            self.doc.undo_stack.push(RemoveRecording(self.doc, self.doc.current))

    def step(self, step: int) -> None:
        """Select the next (``step`` = 1) or previous (-1) recording, round the list."""
        n = len(self.doc.recordings)
        if n:
            self.doc.set_current((self.doc.current + step) % n)

    # -- the selected recording's role and fit span ---------------------------------------
    def _role_row(self) -> QtWidgets.QHBoxLayout:
        self.role = QtWidgets.QComboBox()
        self.role.setObjectName("role_combo")
        self.role.addItems(list(ROLES))
        self.role.setToolTip(_ROLE_TIP)
        self.role.activated.connect(self._on_role)
        self.span = QtWidgets.QSpinBox()
        self.span.setObjectName("fit_span_spin")
        self.span.setRange(5, 100)
        self.span.setSingleStep(5)
        self.span.setPrefix("fit the first ")
        self.span.setSuffix(" %")
        self.span.setKeyboardTracking(False)
        self.span.setToolTip("the part of a fit recording the refinement fits, from its start; "
                             "the rest of it validates (100 %: all of it is fitted)")
        self.span.valueChanged.connect(self._on_span)
        row = QtWidgets.QHBoxLayout()
        row.addWidget(QtWidgets.QLabel("Role:"))
        row.addWidget(self.role)
        row.addWidget(self.span, 1)
        return row

    def _show_role(self) -> None:
        d = self.doc
        has = d.recording is not None
        # what a running refinement was computed from stays as it is until it ends
        self.role.setEnabled(has and not d.locked)
        with QtCore.QSignalBlocker(self.role), QtCore.QSignalBlocker(self.span):
            if not has:
                self.span.setEnabled(False)
                return
            ref, rec = d.pairs[d.current]
            takes = takes_part(rec)  # without phones or data: nothing to fit or judge
            if takes:
                self.role.setCurrentText(ref.role)
            else:  # no role in fitting: the box says so, not "fit"
                self.role.setCurrentIndex(-1)
                self.role.setPlaceholderText("none")
            self.role.setToolTip(role_text(ref, rec) if not takes else _ROLE_TIP)
            self.role.setEnabled(takes and not d.locked)
            self.span.setEnabled(takes and ref.role == FIT and not d.locked)
            if takes and ref.role == FIT:
                self.span.setSpecialValueText("")
                self.span.setMinimum(5)
                self.span.setValue(span_percent(ref, rec))
            else:  # no share of it is fitted: the box says so, not the last fit's share
                self.span.setMinimum(0)
                self.span.setSpecialValueText("all of it validates" if takes
                                              else "not fitted: " + no_part(rec))
                self.span.setValue(0)

    def _on_role(self, index: int) -> None:
        d = self.doc
        if d.recording is None or d.locked:
            return
        ref = d.pairs[d.current][0]
        role = self.role.itemText(index)
        if role != ref.role:
            d.undo_stack.push(SetRecordingRef(
                d, d.current, role, ref.fit_span,
                f"role of {ref.id}: {ref.role} \u2192 {role}"))

    def _on_span(self, percent: int) -> None:
        d = self.doc
        if d.recording is None or d.locked:
            return
        ref, rec = d.pairs[d.current]
        span = fit_span(rec, percent)
        if span != ref.fit_span:
            d.undo_stack.push(SetRecordingRef(
                d, d.current, ref.role, span,
                f"fit span of {ref.id}: the first {percent} %"))


    # -- the selected recording's speech rate -------------------------------------------
    def _rate_row(self) -> QtWidgets.QHBoxLayout:
        self.rate = QtWidgets.QLineEdit()
        self.rate.setObjectName("speech_rate_edit")
        self.rate.setValidator(RateValidator(self.rate))
        self.rate.setClearButtonEnabled(True)
        self.rate.editingFinished.connect(self._on_rate)
        row = QtWidgets.QHBoxLayout()
        row.addWidget(QtWidgets.QLabel("Rate:"))
        row.addWidget(self.rate, 1)
        row.addWidget(QtWidgets.QLabel("phones/s"))
        return row

    def _labels_rate(self, rec: Recording) -> float | None:
        """The rate of the recording's labels under the preset's label map (what the model
        takes when the user sets none)."""
        return speech_rate(rec.phones, self.doc.preset.label_map)

    def _show_rate(self) -> None:
        d = self.doc
        has = d.recording is not None
        self.rate.setEnabled(has and not d.locked)
        with QtCore.QSignalBlocker(self.rate):
            if not has:
                self.rate.clear()
                self.rate.setPlaceholderText("")
                return
            ref = d.pairs[d.current][0]
            self.rate.setText("" if ref.rate_override is None else f"{ref.rate_override:g}")
        self._show_rate_hint()

    def _show_rate_hint(self, phoneme: str = "", channel: str = "") -> None:
        """The labels' rate as the field's placeholder and tooltip (it follows the preset's
        label map, which decides what is a pause)."""
        d = self.doc
        if phoneme or channel or d.recording is None:
            return
        labels = self._labels_rate(d.recording)
        from_labels = "no phones" if labels is None else f"{labels:.2f}"
        self.rate.setPlaceholderText(f"{from_labels} (from the labels)")
        self.rate.setToolTip(
            "the speech rate the model takes for this recording, in phones per second (with a "
            "preset's T_rate it moves the targets); empty: the rate of its labels, "
            f"{from_labels} phones/s over the non-rest phones")

    def _on_rate(self) -> None:
        d = self.doc
        if d.recording is None or d.locked:
            return
        ref = d.pairs[d.current][0]
        text = self.rate.text().strip()
        try:
            rate = None if not text else check_speech_rate(float(text))
        except ValueError as exc:
            self._show_rate()  # not a usable rate: back to what the session holds, and why
            QtWidgets.QToolTip.showText(self.rate.mapToGlobal(QtCore.QPoint()),
                                        f"not set: {exc}", self.rate)
            return
        if rate != ref.rate_override:
            shown = "from the labels" if rate is None else f"{rate:g} phones/s"
            d.undo_stack.push(SetRecordingRate(d, d.current, rate,
                                               f"speech rate of {ref.id}: {shown}"))


#: what each narrow column must show whole (its width follows the font); the name column
#: takes what the panel has beside them, from :data:`_NAME_PX` to :data:`_NAME_MAX_PX` (the
#: warnings get what is left, else the table scrolls)
_SAMPLES = {SPEAKER: "speaker", ROLE: "validate", DURATION: "20.08", RMSE: "RMSE"}
_NAME_PX, _NAME_MAX_PX = 120, 220


class RecordingsTable(QtWidgets.QTableView):
    """The table of recordings; its name column widens with the panel."""

    def fit_columns(self) -> None:
        """The narrow columns as wide as their samples, the name column the rest."""
        fm = self.fontMetrics()
        for col, sample in _SAMPLES.items():
            self.setColumnWidth(col, fm.horizontalAdvance(sample) + 10)
        room = self.viewport().width() - sum(self.columnWidth(c) for c in _SAMPLES)
        self.setColumnWidth(NAME, min(max(room, _NAME_PX), _NAME_MAX_PX))

    def resizeEvent(self, ev: QtGui.QResizeEvent) -> None:  # noqa: N802 (Qt API)
        super().resizeEvent(ev)
        self.fit_columns()


class _ElideRight(QtWidgets.QStyledItemDelegate):
    """A column cut at its end (a warning reads from its start), not in its middle."""

    def initStyleOption(self, option: QtWidgets.QStyleOptionViewItem,  # noqa: N802
                        index: QtCore.QModelIndex) -> None:
        super().initStyleOption(option, index)
        option.textElideMode = QtCore.Qt.TextElideMode.ElideRight


class RateValidator(QtGui.QDoubleValidator):
    """Speech rates 0-1000 phones/s with "." as the decimal point whatever the desktop's
    language, a "," typed becoming one (never a thousands separator: "12,5" is 12.5 phones/s,
    not 125); an empty field is accepted too (it means: the rate of the labels)."""

    def __init__(self, parent: QtCore.QObject | None = None) -> None:
        super().__init__(0.0, MAX_SPEECH_RATE, 3, parent)
        self.setNotation(QtGui.QDoubleValidator.Notation.StandardNotation)
        self.setLocale(QtCore.QLocale.c())

    def validate(self, text: str, pos: int) -> object:
        text = text.replace(",", ".")
        if not text.strip():
            return QtGui.QValidator.State.Acceptable, text, pos
        return super().validate(text, pos)

    def fixup(self, text: str) -> str:  # Qt's drops "," as a group separator
        return text.replace(",", ".")
