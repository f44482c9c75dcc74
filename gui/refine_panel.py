"""The Refinement panel: the session's refinement settings, Refine / Cross-validate and
Cancel, the running worker, the proposal against its seed on the fit and the validation parts
with its warnings, what it decided and on what evidence, Accept and Reject, and the session's
history of refinements."""

from __future__ import annotations

import dataclasses
import html
import threading
import time
from collections.abc import Collection, Mapping, Sequence
from typing import TYPE_CHECKING, Any

from PySide6 import QtCore, QtWidgets

from core import report
from core.conditioning import data_text
from core.errors import UserError
from core.options import RefineOptions
from core.recording_refs import FIT, takes_part
from core.session import fit_and_validation
from core.speakers import part_speakers

from .commands import DecideProposal
from .document import Document
from .fit_view import FitView
from .messages import Messages
from .refine_settings import RefineSettings
from .refine_tables import (
    details_dialog,
    fill_proposal,
    fill_warnings,
    proposal_table,
    warning_target,
    warnings_table,
)
from .refine_worker import Progress, RefineWorker

if TYPE_CHECKING:  # jax loads with core.refine: only when a refinement runs
    from core.refine import RefineResult
    from core.selection import Candidate

REFINE_HINT = ("Refine fits the parameters ticked free (Parameters panel) to the fit parts "
               "of the recordings and judges it on the validation parts; Cross-validate "
               "also chooses the prior's strength λ and what moves by cross-validation over "
               "the fit recordings, then refits on all of them. You then accept or reject "
               "the proposal.")
_HISTORY_TIP = ("refinements of this session, newest first: accepted or rejected, the fitted "
                "channels' RMSE before\u2192after, when; saved with the session. Undo (Ctrl+Z) "
                "takes the last one back.")


SEED_CAPTION = "The proposal against the seed (the values it started from), in mm:"


def _button(text: str, name: str, tip: str) -> QtWidgets.QPushButton:
    b = QtWidgets.QPushButton(text)
    b.setObjectName(name)
    b.setToolTip(tip)
    b.setProperty("tip", tip)
    return b


def _label(text: str) -> QtWidgets.QLabel:
    label = QtWidgets.QLabel(text)
    label.setWordWrap(True)
    label.setMinimumWidth(10)
    return label


def decision_html(lines: Sequence[str], overfitting: Collection[str]) -> str:
    """The decision lines as the panel shows them, those of a channel that overfits
    (:func:`core.report.overfitting`) in red."""
    return "<br>".join(
        f'<span style="color:#aa0000">{html.escape(line)}</span>'
        if line.split(":", 1)[0] in overfitting else html.escape(line) for line in lines)


class RefinePanel(QtWidgets.QWidget):
    """Runs one refinement at a time on the document's session and shows its proposal."""

    #: a refinement started or ended, or a proposal came or went (actions follow)
    stateChanged = QtCore.Signal()

    def __init__(self, doc: Document, messages: Messages,
                 parent: QtWidgets.QWidget | None = None) -> None:
        super().__init__(parent)
        self.doc, self.messages = doc, messages
        self.worker: RefineWorker | None = None
        #: the candidates of Cross-validate (None: core.selection.GRID)
        self.selection_grid: Sequence[Candidate] | None = None
        self._t0 = 0.0
        self.data = "raw"  # the data the last refinement compared with
        self._history_shown: int | None = None
        self.settings = RefineSettings(doc)
        self.settings_btn = QtWidgets.QToolButton()
        self.settings_btn.setObjectName("settings_toggle")
        self.settings_btn.setText("Settings")
        self.settings_btn.setCheckable(True)
        self.settings_btn.setChecked(True)
        self.settings_btn.setAutoRaise(True)
        self.settings_btn.setToolButtonStyle(QtCore.Qt.ToolButtonStyle.ToolButtonTextBesideIcon)
        self.settings_btn.setToolTip("show or hide the refinement settings (folded while a "
                                     "proposal is shown, to give its tables the room)")
        self.settings_btn.toggled.connect(self._fold_settings)
        self._fold_settings(True)
        self.refine_btn = _button("Refine (Ctrl+R)", "refine_button",
                                  "run the guarded refinement of the free parameters on the "
                                  "fit parts with the settings above, judged on the "
                                  "validation parts; the result is a proposal you accept or "
                                  "reject")
        self.select_btn = _button("Cross-validate", "select_button",
                                  "model selection: refine under several strengths of the "
                                  "prior λ and sets of free parameters, each judged by "
                                  "cross-validation over the fit recordings (folds of "
                                  "utterances it did not see); keep per channel the best, "
                                  "refitted on all fit recordings. Validation parts take no "
                                  "part: they judge the result")
        self.cancel_btn = _button("Cancel", "cancel_button", "stop the running refinement (Esc)")
        self.cancel_btn.setEnabled(False)
        self.progress = QtWidgets.QProgressBar()
        self.progress.setObjectName("refine_progress")
        self.progress.setRange(0, 0)  # busy until the first report (the compile)
        self.progress.setVisible(False)
        self._max_iter = 1
        self._what = "Refining"
        self.refine_status = _label(REFINE_HINT)
        self.blocked = _label("")
        self.blocked.setObjectName("refine_blocked")
        self.blocked.setStyleSheet("color: #8a5a00")
        self.decision = _label("")
        self.decision.setObjectName("fit_decision")
        self.decision.setStyleSheet("font-weight: bold")
        self.decision.setTextFormat(QtCore.Qt.TextFormat.RichText)
        self.stale = _label("")
        self.stale.setObjectName("proposal_stale")
        self.stale.setStyleSheet("color: #8a5a00; font-weight: bold")
        self.proposal_caption = _label(SEED_CAPTION)
        self.proposal_table = proposal_table()
        self.warnings_label = _label("Look at:")
        self.warnings = warnings_table()
        self.warnings.cellClicked.connect(self._on_warning)
        self.details_btn = _button("Details\u2026", "details_button",
                                   "the whole report of the proposal as text")
        self.details_btn.clicked.connect(self.show_details)
        self.details: QtWidgets.QDialog | None = None
        self.view = FitView(doc, self)
        self.residuals_btn = _button("Residuals", "residuals_button",
                                     "plot data \u2212 model of the proposal (and of the "
                                     "current values) on the selected channel")
        self.compare_btn = _button("Compare", "compare_button",
                                   "draw the previous accepted values, the current values "
                                   "and the proposal as three curves on the selected channel")
        for b, show in ((self.residuals_btn, self.view.show_residuals),
                        (self.compare_btn, self.view.show_compare)):
            b.setCheckable(True)
            b.toggled.connect(show)
        self.view.closed.connect(self._on_view_closed)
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
        self.tabs = QtWidgets.QTabWidget()
        self.tabs.setObjectName("refine_tabs")
        self._lay_out()
        self.refine_btn.clicked.connect(self.start)
        self.select_btn.clicked.connect(self.start_selection)
        self.cancel_btn.clicked.connect(self.cancel)
        self.accept_btn.clicked.connect(self.accept)
        self.reject_btn.clicked.connect(self.reject)
        doc.aboutToReset.connect(self._on_reset)
        doc.proposalChanged.connect(self._show_proposal)
        doc.historyChanged.connect(self._show_history)
        doc.recordingsChanged.connect(self._update_buttons)
        doc.changed.connect(self._show_stale)
        self._show_proposal()
        self._show_history()

    def _lay_out(self) -> None:
        """One column: the buttons (the settings' toggle first), the settings, what the run
        says and decided, Accept and Reject; then the proposal's errors, what to look at and
        the history as tabs, each with the panel's whole height below (one above the other, a
        table had room for a row and a half at 1600 x 1000)."""
        g = QtWidgets.QVBoxLayout(self)
        g.setContentsMargins(4, 4, 4, 4)
        buttons = QtWidgets.QHBoxLayout()
        for w in (self.settings_btn, self.refine_btn, self.select_btn, self.cancel_btn):
            buttons.addWidget(w)
        buttons.addWidget(self.progress, 1)
        g.addLayout(buttons)
        g.addWidget(self.settings)  # under its toggle, on the buttons' row
        for w in (self.blocked, self.refine_status, self.decision, self.stale):
            g.addWidget(w)
        decide = QtWidgets.QHBoxLayout()
        for w in (self.accept_btn, self.reject_btn, self.details_btn, self.residuals_btn,
                  self.compare_btn):
            decide.addWidget(w)
        decide.addStretch(1)
        g.addLayout(decide)
        errors = QtWidgets.QWidget()
        lay = QtWidgets.QVBoxLayout(errors)
        lay.setContentsMargins(2, 2, 2, 2)
        lay.addWidget(self.proposal_caption)
        lay.addWidget(self.proposal_table, 1)
        look = QtWidgets.QWidget()
        lay = QtWidgets.QVBoxLayout(look)
        lay.setContentsMargins(2, 2, 2, 2)
        lay.addWidget(self.warnings_label)
        lay.addWidget(self.warnings, 1)
        history = QtWidgets.QWidget()
        lay = QtWidgets.QVBoxLayout(history)
        lay.setContentsMargins(2, 2, 2, 2)
        lay.addWidget(self.history_label)
        lay.addWidget(self.history, 1)
        for w, text in ((errors, "Proposal"), (look, "Look at"), (history, "History")):
            self.tabs.addTab(w, text)
        g.addWidget(self.tabs, 1)

    # ---- state
    def running(self) -> bool:
        return self.worker is not None

    def why_not(self) -> str:
        """Why nothing can be refined on the session's recordings ("" when it can)."""
        pairs = self.doc.pairs
        if not pairs:
            return "Refine needs a recording: add one (File \u2192 Open Recordings)."
        if not any(takes_part(rec) for _, rec in pairs):
            return ("Refine needs a recording with phone labels and recorded data: "
                    + ("none has phone labels" if not any(r.phones for _, r in pairs)
                       else "the labelled ones have no data (synthesised from phones)")
                    + ", so the model has nothing to be fitted to.")
        if not any(ref.role == FIT and takes_part(rec) for ref, rec in pairs):
            return ("Refine needs a recording with the role fit (Recordings panel): every "
                    "labelled recording only validates.")
        return ""

    def can_refine(self) -> bool:
        return not self.running() and not self.why_not()

    def can_select(self) -> bool:
        return self.can_refine()

    def can_accept(self) -> bool:
        return self.can_reject() and self.doc.proposal is not None and self.doc.proposal.ok

    def can_reject(self) -> bool:
        return self.doc.proposal is not None and not self.running()

    def _update_buttons(self) -> None:
        why = self.why_not()
        self.blocked.setText(why)
        self.blocked.setVisible(bool(why))
        for b in (self.refine_btn, self.select_btn):
            b.setToolTip(why or b.property("tip"))
        self.refine_btn.setEnabled(self.can_refine())
        self.select_btn.setEnabled(self.can_select())
        self.cancel_btn.setEnabled(self.running())
        self.accept_btn.setEnabled(self.can_accept())
        self.reject_btn.setEnabled(self.can_reject())
        self.details_btn.setEnabled(self.doc.proposal is not None)
        self.settings.setEnabled(not self.running())
        self.progress.setVisible(self.running())
        self.stateChanged.emit()

    # ---- the worker's lifetime
    def refine_options(self) -> RefineOptions:
        """Options of the next refinement: the session's settings (tests and the bench may
        replace this)."""
        return dataclasses.replace(self.doc.session.settings)

    def start(self) -> None:
        """Refine on the fit parts, judged on the validation parts."""
        self._start(selection=False)

    def start_selection(self) -> None:
        """Model selection (:func:`core.selection.select`) on the fit and validation parts."""
        self._start(selection=True)

    def _start(self, selection: bool) -> None:
        if not (self.can_select() if selection else self.can_refine()):
            return
        try:
            options = self.refine_options()
            options.check()
        except (UserError, ValueError) as exc:
            self.messages.error("Cannot refine", str(exc))
            return
        fit, validation = fit_and_validation(self.doc.pairs)
        speakers = part_speakers(self.doc.pairs)
        if not fit:
            self.messages.error("Cannot refine", self.why_not() or "no fit recording")
            return
        self.doc.set_proposal(None)
        preset, session, grid = self.doc.preset.copy(), self.doc.session, self.selection_grid
        #: which data the refinement compares with (its reports say it)
        self.data = data_text(session.lowpass)

        def job(progress: Progress, cancel: threading.Event) -> RefineResult:
            if selection:
                from core.selection import GRID, select

                return select(session, fit, validation, options, GRID if grid is None
                              else grid, progress=progress, cancel=cancel, speakers=speakers)
            from core.refine import refine

            return refine([r for _, r in fit], preset, session, options, progress=progress,
                          cancel=cancel, names=[n for n, _ in fit], validation=validation,
                          speakers=speakers)

        w = RefineWorker(job, session, self)
        w.progressed.connect(self._on_progress)
        w.done.connect(self._on_done)
        w.failed.connect(self._on_failed)
        w.finished.connect(self._on_finished)
        self.worker = w
        self.doc.set_locked(True)  # an edit now would be lost on Accept
        self._t0 = time.monotonic()
        self._what = what = "Cross-validating" if selection else "Refining"
        self._max_iter = options.max_iter
        self.progress.setRange(0, 0)
        self.refine_status.setText(f"{what}\u2026 (the first run compiles the model, which "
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

    def _on_progress(self, info: Mapping[str, Any]) -> None:
        if self._current():
            el = time.monotonic() - self._t0
            self.refine_status.setText(f"{self._what}\u2026 {el:.0f} s  "
                                       f"{report.progress_line(info)}")
            steps = report.progress_steps(info, self._max_iter)
            if steps is not None:
                done, total, unit = steps
                self.progress.setFormat(f"%v of %m {unit}")  # before the value it counts
                self.progress.setRange(0, total)
                self.progress.setValue(min(done, total))

    def _on_done(self, result: RefineResult) -> None:
        if self._current():
            self.doc.set_proposal(result)
            self.refine_status.setText(f"{report.summary_line(result)} (data {self.data})")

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
    def _fold_settings(self, shown: bool) -> None:
        self.settings.setVisible(shown)
        self.settings_btn.setArrowType(QtCore.Qt.ArrowType.DownArrow if shown
                                       else QtCore.Qt.ArrowType.RightArrow)

    def _show_proposal(self) -> None:
        res = self.doc.proposal
        self.settings_btn.setChecked(res is None)  # a proposal: its tables take the room
        self.tabs.setTabVisible(0, res is not None)
        self.tabs.setTabVisible(1, res is not None)
        self.tabs.setCurrentIndex(0 if res is not None else 2)
        fill_proposal(self.proposal_table, res)
        fill_warnings(self.warnings, res)
        n = self.warnings.rowCount()
        self.warnings.setVisible(bool(n))
        self.warnings_label.setText(f"Look at ({n}): click a row to select its phoneme and "
                                    "channel" if n else "Nothing to look at.")
        self.tabs.setTabText(1, f"Look at ({n})")
        decision = [] if res is None else report.decision_lines(res)
        self.decision.setText(decision_html(decision, {} if res is None else
                                            report.overfitting(res)))
        self.decision.setToolTip("" if res is None else "\n".join(
            [f"{ch}: {report.evidence_line(st)}" for ch, st in res.statistics.items()]
            + report.statistics_text(res.statistics)))
        self.decision.setVisible(bool(decision))
        self._show_stale()
        self.view.refresh()
        self._update_buttons()

    def _show_stale(self, phoneme: str = "", channel: str = "") -> None:
        """Values edited since the proposal arrived: the panel names them; Accept keeps
        them and takes the proposal's values elsewhere."""
        edits = self.doc.proposal_edits(phoneme, channel)
        self.stale.setVisible(bool(edits))
        self.proposal_caption.setText(SEED_CAPTION if not edits else
                                      "The proposal against its seed (the values it started "
                                      "from, before your edits), in mm:")
        if edits:
            self.stale.setText(f"You changed {edits.names()} since the proposal arrived: "
                               "Accept keeps your values there and takes the proposal's "
                               "everywhere else.")

    def _on_warning(self, row: int, _column: int) -> None:
        target = warning_target(self.warnings, row)
        if target is not None:
            self.doc.select(*target)

    def show_details(self) -> None:
        if self.doc.proposal is not None:
            self.details = details_dialog(self, self.doc.proposal, self.data)

    def _on_view_closed(self) -> None:
        for b in (self.residuals_btn, self.compare_btn):
            with QtCore.QSignalBlocker(b):
                b.setChecked(False)

    def accept(self) -> None:
        self._decide(True)

    def reject(self) -> None:
        self._decide(False)

    def _decide(self, accepted: bool) -> None:
        """Accept or reject the proposal: one undo step, and the proposal is gone."""
        res = self.doc.proposal
        if res is None or not (self.can_accept() if accepted else self.can_reject()):
            return
        keep = self.doc.proposal_edits()
        self.doc.undo_stack.push(DecideProposal(self.doc, res, accepted=accepted, keep=keep))
        self.doc.set_proposal(None)
        kept = (f" Kept your values of {keep.names()}, changed after the proposal arrived."
                if accepted and keep else "")
        self.refine_status.setText(f"Proposal accepted.{kept} (Ctrl+Z undoes it)"
                                   if accepted else "Proposal rejected.")

    def _show_history(self) -> None:
        self.history.clear()
        entries = self.doc.history()
        for entry in reversed(entries):
            item = QtWidgets.QListWidgetItem(report.history_line(entry))
            item.setToolTip(report.history_details(entry))
            self.history.addItem(item)
        self.history_label.setText(f"History ({len(entries)})" if entries
                                   else "History (no refinement yet)")
        self.tabs.setTabText(2, f"History ({len(entries)})")
        shown = self._history_shown
        if shown is not None and len(entries) < shown and self.doc.proposal is None \
                and not self.running():
            self.refine_status.setText("The last accept/reject was undone (Redo brings it "
                                       "back).")
        self._history_shown = len(entries)
