"""The Refinement panel: Refine and Cancel, the running worker, the proposal against its
seed, Accept and Reject, and the session's history of refinements."""

from __future__ import annotations

import math
import time
from typing import TYPE_CHECKING

from PySide6 import QtCore, QtGui, QtWidgets

from core.errors import UserError

from . import backend
from .commands import DecideProposal
from .document import Document
from .messages import Messages, fmt_mm
from .refine_worker import RefineWorker

if TYPE_CHECKING:  # jax loads with core.refine: only when a refinement runs
    from core.refine import RefineOptions, RefineResult

REFINE_HINT = ("Refine fits the parameters ticked free (Parameters panel) to the recordings; "
               "you then accept or reject the proposal.")
_HISTORY_TIP = ("refinements of this session, newest first: accepted or rejected, the fitted "
                "channels' RMSE before\u2192after, when; saved with the session. Undo (Ctrl+Z) "
                "takes the last one back.")
_TABLE_TIP = ("error of the seed (the values before the refinement) and of the proposal on "
              "the fitted channels: per recording, and pooled over them (weighted by their "
              "frames) when there are several; red: the proposal is worse there. The Error "
              "table on the left is the selected recording alone, on every channel.")


def _button(text: str, name: str, tip: str) -> QtWidgets.QPushButton:
    b = QtWidgets.QPushButton(text)
    b.setObjectName(name)
    b.setToolTip(tip)
    return b


def _label(text: str) -> QtWidgets.QLabel:
    label = QtWidgets.QLabel(text)
    label.setWordWrap(True)
    label.setMinimumWidth(10)
    return label


class RefinePanel(QtWidgets.QWidget):
    """Runs one refinement at a time on the document's session and shows its proposal."""

    #: a refinement started or ended, or a proposal came or went (actions follow)
    stateChanged = QtCore.Signal()

    def __init__(self, doc: Document, messages: Messages,
                 parent: QtWidgets.QWidget | None = None) -> None:
        super().__init__(parent)
        self.doc, self.messages = doc, messages
        self.worker: RefineWorker | None = None
        self._t0 = 0.0
        self._history_shown: int | None = None
        self.refine_btn = _button("Refine (Ctrl+R)", "refine_button",
                                  "run the guarded refinement of the free parameters on the "
                                  "session's recordings and fit channels; the result is a "
                                  "proposal you accept or reject")
        self.cancel_btn = _button("Cancel", "cancel_button", "stop the running refinement (Esc)")
        self.cancel_btn.setEnabled(False)
        self.progress = QtWidgets.QProgressBar()
        self.progress.setRange(0, 0)
        self.progress.setVisible(False)
        self.refine_status = _label(REFINE_HINT)
        self.proposal_caption = _label(
            "The proposal against the seed (the values it started from), in mm:")
        self.proposal_table = self._proposal_table()
        self.warnings = _label("")
        self.warnings.setStyleSheet("color: #a04000")
        self.accept_btn = _button("Accept", "accept_button", "apply the proposal (dashed "
                                  "purple) as one undo step (Ctrl+Return)")
        self.reject_btn = _button("Reject", "reject_button", "discard the proposal; it is kept "
                                  "in the history as rejected")
        self.history = QtWidgets.QListWidget()
        self.history.setObjectName("history_list")
        self.history.setWordWrap(True)
        self.history.setAlternatingRowColors(True)
        self.history.setToolTip(_HISTORY_TIP)
        self.history_label = QtWidgets.QLabel("History")
        self._lay_out()
        self.refine_btn.clicked.connect(self.start)
        self.cancel_btn.clicked.connect(self.cancel)
        self.accept_btn.clicked.connect(self.accept)
        self.reject_btn.clicked.connect(self.reject)
        doc.aboutToReset.connect(self._on_reset)
        doc.proposalChanged.connect(self._show_proposal)
        doc.historyChanged.connect(self._show_history)
        doc.recordingsChanged.connect(self._update_buttons)
        self._show_proposal()
        self._show_history()

    def _proposal_table(self) -> QtWidgets.QTableWidget:
        t = QtWidgets.QTableWidget(0, 5)
        t.setObjectName("proposal_table")
        t.setHorizontalHeaderLabels(
            ["channel", "recording", "RMSE before", "RMSE after", "MAE after"])
        t.verticalHeader().setVisible(False)
        t.setToolTip(_TABLE_TIP)
        # as tall as a few channels: Accept and Reject stay right under the numbers
        t.setMinimumHeight(90)
        t.setMaximumHeight(200)
        t.setEditTriggers(QtWidgets.QAbstractItemView.EditTrigger.NoEditTriggers)
        header = t.horizontalHeader()
        for col in range(5):
            header.setSectionResizeMode(
                col, QtWidgets.QHeaderView.ResizeMode.Stretch if col == 1
                else QtWidgets.QHeaderView.ResizeMode.ResizeToContents)
        t.setTextElideMode(QtCore.Qt.TextElideMode.ElideRight)
        t.setWordWrap(False)
        return t

    def _lay_out(self) -> None:
        g = QtWidgets.QGridLayout(self)
        g.setContentsMargins(4, 4, 4, 4)
        g.addWidget(self.refine_btn, 0, 0)
        g.addWidget(self.cancel_btn, 0, 1)
        g.addWidget(self.progress, 0, 2)
        for row, w in enumerate((self.refine_status, self.proposal_caption,
                                 self.proposal_table, self.warnings), start=1):
            g.addWidget(w, row, 0, 1, 3)
        g.addWidget(self.accept_btn, 5, 0)
        g.addWidget(self.reject_btn, 5, 1)
        g.setRowStretch(6, 1)
        hist_box = QtWidgets.QWidget()
        hl = QtWidgets.QVBoxLayout(hist_box)
        hl.setContentsMargins(0, 0, 0, 0)
        hl.addWidget(self.history_label)
        hl.addWidget(self.history)
        g.addWidget(hist_box, 0, 3, 7, 1)
        g.setColumnStretch(2, 2)
        g.setColumnStretch(3, 1)

    # ---- state
    def running(self) -> bool:
        return self.worker is not None

    def can_refine(self) -> bool:
        return not self.running() and bool(self.doc.recordings)

    def can_accept(self) -> bool:
        return self.can_reject() and self.doc.proposal is not None and self.doc.proposal.ok

    def can_reject(self) -> bool:
        return self.doc.proposal is not None and not self.running()

    def _update_buttons(self) -> None:
        self.refine_btn.setEnabled(self.can_refine())
        self.cancel_btn.setEnabled(self.running())
        self.accept_btn.setEnabled(self.can_accept())
        self.reject_btn.setEnabled(self.can_reject())
        self.progress.setVisible(self.running())
        self.stateChanged.emit()

    # ---- the worker's lifetime
    def refine_options(self) -> RefineOptions:
        """Options of the next refinement (tests and the bench may replace this)."""
        return backend.refine_options(self.doc.session)

    def start(self) -> None:
        if not self.can_refine():
            return
        try:
            options = self.refine_options()
        except UserError as exc:
            self.messages.error("Cannot refine", str(exc))
            return
        self.doc.set_proposal(None)
        w = RefineWorker(self.doc.recordings, self.doc.preset, self.doc.session, options, self)
        w.progressed.connect(self._on_progress)
        w.done.connect(self._on_done)
        w.failed.connect(self._on_failed)
        w.finished.connect(self._on_finished)
        self.worker = w
        self.doc.set_locked(True)  # an edit now would be lost on Accept
        self._t0 = time.monotonic()
        self.refine_status.setText("Refining\u2026 (the first run compiles the model, which "
                                   "takes a few seconds)")
        self._update_buttons()
        w.start()

    def cancel(self) -> None:
        if self.worker is not None:
            self.worker.cancel()
            self.refine_status.setText("Cancelling\u2026")

    def shut_down(self, timeout_ms: int = 5000) -> None:
        """Stop the running refinement and wait for its thread (the window closes)."""
        if self.worker is not None:
            self.worker.cancel()
            self.worker.wait(timeout_ms)

    def wait(self, timeout_ms: int = 120_000) -> bool:
        """Block (processing events) until the running refinement ends (tests, bench)."""
        deadline = time.monotonic() + timeout_ms / 1000
        while self.worker is not None and time.monotonic() < deadline:
            QtWidgets.QApplication.processEvents(QtCore.QEventLoop.ProcessEventsFlag.AllEvents, 50)
            time.sleep(0.01)
        return self.worker is None

    def _current(self) -> bool:
        """Whether the reporting worker still runs on the document's session."""
        return self.worker is not None and self.worker.session is self.doc.session

    def _on_progress(self, info: object) -> None:
        if self._current():
            el = time.monotonic() - self._t0
            self.refine_status.setText(f"Refining\u2026 {el:.0f} s  "
                                       f"{backend.progress_text(info)}")

    def _on_done(self, result: RefineResult) -> None:
        if self._current():
            self.doc.set_proposal(result)
            self.refine_status.setText(backend.result_summary(result))

    def _on_failed(self, message: str) -> None:
        if self._current():
            self.refine_status.setText("The refinement failed.")
            self.messages.error("Refinement failed", message)

    def _on_finished(self) -> None:
        if self.worker is not None:
            self.worker.deleteLater()
        self.worker = None
        self.doc.set_locked(False)
        self._update_buttons()

    def _on_reset(self) -> None:
        """Another session: a running refinement of the old one is cancelled, and its
        outcome, when it comes, is dropped."""
        self.cancel()
        self._history_shown = None
        self.refine_status.setText(REFINE_HINT)

    # ---- the proposal and the decision
    def _show_proposal(self) -> None:
        res = self.doc.proposal
        t = self.proposal_table
        self.proposal_caption.setVisible(res is not None)
        if res is None:
            t.setRowCount(0)
            self.warnings.setText("")
            self._update_buttons()
            return
        rows = backend.proposal_rows_by_recording(res)
        t.setRowCount(len(rows))
        for r, (ch, rec, before, after, mae_after) in enumerate(rows):
            worse = math.isfinite(before) and math.isfinite(after) and after > before + 5e-3
            for c, text in enumerate((ch, rec, fmt_mm(before), fmt_mm(after),
                                      fmt_mm(mae_after))):
                item = QtWidgets.QTableWidgetItem(text)
                if c == 1 and rec:
                    item.setToolTip(rec if rec != backend.POOLED else
                                    "all recordings, pooled (weighted by their frames)")
                if rec == backend.POOLED:
                    f = item.font()
                    f.setBold(True)
                    item.setFont(f)
                if worse and c == 3:
                    item.setForeground(QtGui.QColor(170, 0, 0))
                    item.setToolTip("the proposal fits this recording worse than the seed")
                t.setItem(r, c, item)
        self.warnings.setText(backend.proposal_warnings(res))
        self._update_buttons()

    def accept(self) -> None:
        res = self.doc.proposal
        if res is None or not self.can_accept():
            return
        self.doc.undo_stack.push(DecideProposal(self.doc, res, accepted=True))
        self.doc.set_proposal(None)
        self.refine_status.setText("Proposal accepted (Ctrl+Z undoes it).")

    def reject(self) -> None:
        res = self.doc.proposal
        if res is None or not self.can_reject():
            return
        self.doc.undo_stack.push(DecideProposal(self.doc, res, accepted=False))
        self.doc.set_proposal(None)
        self.refine_status.setText("Proposal rejected.")

    def _show_history(self) -> None:
        self.history.clear()
        entries = self.doc.history()
        for entry in reversed(entries):
            item = QtWidgets.QListWidgetItem(backend.history_text(entry))
            item.setToolTip(backend.history_details(entry))
            self.history.addItem(item)
        self.history_label.setText(f"History ({len(entries)})" if entries
                                   else "History (no refinement yet)")
        shown = self._history_shown
        if shown is not None and len(entries) < shown and self.doc.proposal is None \
                and not self.running():
            self.refine_status.setText("The last accept/reject was undone (Redo brings it "
                                       "back).")
        self._history_shown = len(entries)
