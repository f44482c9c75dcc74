"""The session's signal filter in the window: one dialog (*Model > Signal Filter…*) and one
undo step per change.

The filter is the session's zero-phase low-pass (:class:`core.conditioning.LowPass`): the
plots draw the filtered data, the error figures and the refinement compare with them, and
the raw data can be drawn beside them (*View > Show Raw Data*).
"""

from __future__ import annotations

from PySide6 import QtGui, QtWidgets

from core.conditioning import MAX_ORDER, LowPass, data_text

from .document import Document
from .plots import PlotStack


class SetLowPass(QtGui.QUndoCommand):
    """Set (or remove: None) the session's low-pass filter."""

    def __init__(self, doc: Document, old: LowPass | None, new: LowPass | None) -> None:
        super().__init__(f"signal filter: {data_text(old)} \u2192 {data_text(new)}")
        self.doc, self.old, self.new = doc, old, new

    def redo(self) -> None:
        self.doc.apply_lowpass(self.new)

    def undo(self) -> None:
        self.doc.apply_lowpass(self.old)


class FilterDialog(QtWidgets.QDialog):
    """Cutoff and order of the session's low-pass; OK refuses, in words, a filter the
    recordings cannot take (a cutoff not below a recording's Nyquist frequency)."""

    def __init__(self, doc: Document, parent: QtWidgets.QWidget | None = None) -> None:
        super().__init__(parent)
        self.doc = doc
        self.setObjectName("signal_filter")
        self.setWindowTitle("Signal filter")
        self.setMinimumWidth(460)  # the notes wrap in lines of a readable length
        lp = doc.session.lowpass
        self.enabled = QtWidgets.QCheckBox("Low-pass filter the data (zero phase)")
        self.enabled.setChecked(lp is not None)
        self.cutoff = QtWidgets.QDoubleSpinBox()
        self.cutoff.setObjectName("cutoff")
        self.cutoff.setRange(0.0, 100_000.0)
        self.cutoff.setDecimals(1)
        self.cutoff.setSuffix(" Hz")
        self.cutoff.setValue(12.0 if lp is None else lp.cutoff_hz)
        self.order = QtWidgets.QSpinBox()
        self.order.setObjectName("order")
        self.order.setRange(0, MAX_ORDER + 10)  # out of range is refused in words, not clamped
        self.order.setValue(4 if lp is None else lp.order)
        rates = sorted({rec.rate for rec in doc.recordings})
        nyq = ", ".join(f"{r / 2:g}" for r in rates)
        self.note = QtWidgets.QLabel(
            "Butterworth, run forwards and backwards (no lag) over each stretch between "
            "gaps. Fit and error figures compare with the filtered data."
            + (f"\nNyquist frequency of the recordings: {nyq} Hz." if rates else ""))
        self.note.setWordWrap(True)
        self.problem = QtWidgets.QLabel("")
        self.problem.setObjectName("filter_problem")
        self.problem.setStyleSheet("color: #b00000")
        self.problem.setWordWrap(True)
        form = QtWidgets.QFormLayout()
        form.addRow(self.enabled)
        form.addRow("Cutoff:", self.cutoff)
        form.addRow(f"Order (1\u2013{MAX_ORDER}):", self.order)
        buttons = QtWidgets.QDialogButtonBox(QtWidgets.QDialogButtonBox.StandardButton.Ok
                                             | QtWidgets.QDialogButtonBox.StandardButton.Cancel)
        buttons.accepted.connect(self.accept)
        buttons.rejected.connect(self.reject)
        lay = QtWidgets.QVBoxLayout(self)
        lay.addLayout(form)
        lay.addWidget(self.note)
        lay.addWidget(self.problem)
        lay.addWidget(buttons)
        self.enabled.toggled.connect(self._enable)
        self._enable(self.enabled.isChecked())

    def _enable(self, on: bool) -> None:
        self.cutoff.setEnabled(on)
        self.order.setEnabled(on)

    def chosen(self) -> LowPass | None:
        """The filter set in the dialog (None: off); ValueError says what is wrong."""
        if not self.enabled.isChecked():
            return None
        return LowPass(self.cutoff.value(), self.order.value())

    def accept(self) -> None:
        """Push the change as one undo step, or say why the filter cannot be set."""
        try:
            new = self.chosen()
        except ValueError as exc:
            self.problem.setText(f"Not set: {exc}.")
            return
        why = self.doc.lowpass_problem(new)
        if why:
            self.problem.setText(f"Not set: {why}.")
            return
        old = self.doc.session.lowpass
        if new != old:
            self.doc.undo_stack.push(SetLowPass(self.doc, old, new))
        super().accept()


def edit_signal_filter(doc: Document, parent: QtWidgets.QWidget | None = None
                       ) -> FilterDialog:
    """Open the signal filter dialog (non-blocking); it is returned for the tests."""
    dlg = FilterDialog(doc, parent)
    dlg.setModal(True)
    dlg.show()
    return dlg


def edit_landmark_share(plots: PlotStack, parent: QtWidgets.QWidget | None = None
                        ) -> QtWidgets.QInputDialog:
    """Ask (non-blocking) for the share of peak velocity the landmarks are found at."""
    dlg = QtWidgets.QInputDialog(parent)
    dlg.setObjectName("landmark_share")
    dlg.setWindowTitle("Landmark threshold")
    dlg.setLabelText("Onset and offset at this share of peak velocity (%):")
    dlg.setInputMode(QtWidgets.QInputDialog.InputMode.IntInput)
    dlg.setIntRange(1, 99)
    dlg.setIntValue(round(plots.landmark_share * 100))
    dlg.intValueSelected.connect(lambda v: plots.set_landmarks(share=v / 100))
    dlg.show()
    return dlg
