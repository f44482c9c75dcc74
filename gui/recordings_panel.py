"""The Recordings panel: the session's recordings (the selected one, the overlays) and the
phone at which overlays are aligned."""

from __future__ import annotations

from PySide6 import QtCore, QtGui, QtWidgets

from core.recording import MAX_SPEECH_RATE, Recording, check_speech_rate, speech_rate
from core.recording_refs import takes_part
from core.session import FIT, ROLES, VALIDATE, RecordingRef

from .commands import RemoveRecording, SetRecordingRate, SetRecordingRef
from .curves import segments_of
from .document import Document
from .messages import warnings_line

_ROLE_TIP = ("fit: the refinement fits this recording (or the part of it set on the right); "
             "validate: it only judges the refinement")


class RecordingsPanel(QtWidgets.QWidget):
    """Select a recording to tune on; tick others to overlay them."""

    #: the user asked to add recording files (the window's files open the dialog)
    addRequested = QtCore.Signal()

    def __init__(self, doc: Document, parent: QtWidgets.QWidget | None = None) -> None:
        super().__init__(parent)
        self.doc = doc
        self._warning_icon: QtGui.QIcon = self.style().standardIcon(
            QtWidgets.QStyle.StandardPixmap.SP_MessageBoxWarning)
        self.rec_list = QtWidgets.QListWidget()
        self.rec_list.setObjectName("recordings_list")
        self.rec_list.setWordWrap(True)  # a load warning is a line under the name
        self.rec_list.setToolTip("Recordings of the session. Select one to tune on it; tick "
                                 "others to overlay them (aligned at the phone chosen below).")
        self.rec_list.currentRowChanged.connect(self._on_row)
        self.rec_list.itemChanged.connect(self._on_item)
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
        lay.addWidget(self.rec_list, 1)
        row = QtWidgets.QHBoxLayout()
        row.addWidget(add)
        row.addWidget(remove)
        lay.addLayout(row)
        lay.addLayout(self._role_row())
        lay.addLayout(self._rate_row())
        lay.addWidget(QtWidgets.QLabel("Align overlays at phone:"))
        lay.addWidget(self.align)
        doc.recordingsChanged.connect(self.refresh)
        doc.lockChanged.connect(lambda _locked: (self._show_role(), self._show_rate()))
        doc.changed.connect(self._show_rate_hint)  # a new preset: maybe a new label map
        self.refresh()

    def refresh(self) -> None:
        d = self.doc
        with QtCore.QSignalBlocker(self.rec_list):
            self.rec_list.clear()
            for k, rec in enumerate(d.recordings):
                ref = d.pairs[k][0]
                text = rec.path.name + role_mark(ref, rec)
                tip = (f"{rec.path}\n{rec.format}, {rec.rate:g} Hz, {rec.duration:.2f} s, "
                       f"{len(segments_of(rec))} phones; channels {', '.join(rec.channels)}\n"
                       f"{role_text(ref, rec)}")
                if rec.warnings:
                    text += f"\n\u26a0 {warnings_line(rec.warnings, 48, 'hover')}"
                    tip += "\n\nWhen it was loaded:\n" + "\n".join(
                        f"\u2022 {w}" for w in rec.warnings)
                item = QtWidgets.QListWidgetItem(text)
                if rec.warnings:
                    item.setIcon(self._warning_icon)
                item.setToolTip(tip)
                item.setFlags(item.flags() | QtCore.Qt.ItemFlag.ItemIsUserCheckable)
                item.setCheckState(QtCore.Qt.CheckState.Checked if k in d.overlays
                                   else QtCore.Qt.CheckState.Unchecked)
                self.rec_list.addItem(item)
            self.rec_list.setCurrentRow(d.current if d.recordings else -1)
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

    def _on_row(self, row: int) -> None:
        if row >= 0:
            self.doc.set_current(row)

    def _on_item(self, item: QtWidgets.QListWidgetItem) -> None:
        row = self.rec_list.row(item)
        self.doc.set_overlay(row, item.checkState() == QtCore.Qt.CheckState.Checked)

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


def role_mark(ref: RecordingRef, rec: Recording) -> str:
    """What the list shows after a recording's name when it is not simply fitted whole."""
    why = no_part(rec)
    if why:
        return f"  [{why}: shown only]"
    if ref.role == VALIDATE:
        return "  [validate]"
    return "" if ref.fit_span is None else f"  [fit {span_percent(ref, rec)} %]"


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

