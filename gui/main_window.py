"""The main window: plots, recordings, live error, parameter panel, refinement, menus."""

from __future__ import annotations

import math
import time
from pathlib import Path
from typing import Any

import shiboken6
from PySide6 import QtCore, QtGui, QtWidgets

from core.errors import UserError
from core.jsonio import write_json_atomic
from core.preset import Preset

from . import audio, backend
from .app import collect_garbage_on_the_main_thread
from .commands import AddRecording, DecideProposal, MoveTarget, RemoveRecording, ReplacePreset
from .curves import segments_of
from .document import ALL, Document
from .param_panel import ParamPanel
from .plots import KEY_HTML, PlotStack
from .refine_worker import RefineWorker

APP_NAME = "coartic"
MAX_RECENT = 8
AUTOSAVE_MS = 30_000
SESSION_FILTER = "coartic sessions (*.json);;All files (*)"
PRESET_FILTER = "coartic presets (*.json);;All files (*)"
REFINE_HINT = ("Refine fits the parameters ticked free (Parameters panel) to the recordings; "
               "you then accept or reject the proposal.")
RECORDING_FILTER = ("Recordings (*.mat *.json *.ema *.pos *.lab *.TextGrid *.c3d *.csv *.wav);;"
                    "All files (*)")


def settings() -> QtCore.QSettings:
    """The user's settings (recent files, geometry): never inside a session."""
    app = QtCore.QCoreApplication.instance()
    org = (app.organizationName() if app else "") or APP_NAME
    name = (app.applicationName() if app else "") or APP_NAME
    return QtCore.QSettings(QtCore.QSettings.Format.IniFormat,
                            QtCore.QSettings.Scope.UserScope, org, name)


def autosave_path(session_path: Path | None) -> Path:
    """Beside the session (``<name>.autosave.json``), or in the user's data folder."""
    if session_path is not None:
        return session_path.with_name(session_path.stem + ".autosave.json")
    base = QtCore.QStandardPaths.writableLocation(
        QtCore.QStandardPaths.StandardLocation.AppLocalDataLocation)
    return Path(base or Path.home() / ".coartic") / "unsaved.autosave.json"


def _fmt_mm(v: float) -> str:
    return "\u2013" if v is None or not math.isfinite(v) else f"{v:.2f}"


class MainWindow(QtWidgets.QMainWindow):
    """The tuning workbench around one :class:`Document`."""

    def __init__(self, doc: Document | None = None, *, autosave: bool = True) -> None:
        super().__init__()
        collect_garbage_on_the_main_thread()
        self.setAcceptDrops(True)
        self.setWindowIcon(self.style().standardIcon(
            QtWidgets.QStyle.StandardPixmap.SP_FileDialogContentsView))
        self.doc = doc if doc is not None else Document(backend.new_session())
        self.worker: RefineWorker | None = None
        self.last_message: QtWidgets.QMessageBox | None = None
        self._drag_old: tuple[str, str, float, float] | None = None
        self._autosave_enabled = autosave
        self._autosaved_index = -2
        self.player = audio.AudioPlayer(self)
        self.plots = PlotStack(self.doc)
        central = QtWidgets.QWidget()
        cl = QtWidgets.QVBoxLayout(central)
        cl.setContentsMargins(0, 0, 0, 0)
        cl.setSpacing(0)
        self.key = QtWidgets.QLabel(KEY_HTML)
        self.key.setWordWrap(True)
        self.key.setStyleSheet("background: white; padding: 3px 8px; font-size: 9pt")
        self.key.setToolTip("Click a phone band or a cross to select that phoneme; drag a "
                            "cross to move its target. Wheel: zoom; drag the background: pan; "
                            "Ctrl+0: reset the zoom.")
        cl.addWidget(self.key)
        cl.addWidget(self.plots, 1)
        self.setCentralWidget(central)
        self._build_docks()
        self._build_actions()
        self._build_menus()
        self.status = self.statusBar()
        self._bind(self.doc)
        self.player.positionChanged.connect(self.plots.set_cursor)
        self.player.stateChanged.connect(self._on_play_state)
        self.autosave_timer = QtCore.QTimer(self)
        self.autosave_timer.setInterval(AUTOSAVE_MS)
        self.autosave_timer.timeout.connect(self.autosave)
        if autosave:
            self.autosave_timer.start()
        self.resize(1500, 950)
        self._restore_geometry()

    # ================================================================ construction
    def _build_docks(self) -> None:
        # recordings
        self.rec_list = QtWidgets.QListWidget()
        self.rec_list.setObjectName("recordings_list")
        self.rec_list.setToolTip("Recordings of the session. Select one to tune on it; tick "
                                 "others to overlay them (aligned at the phone chosen below).")
        self.rec_list.currentRowChanged.connect(self._on_rec_row)
        self.rec_list.itemChanged.connect(self._on_rec_item)
        self.align = QtWidgets.QComboBox()
        self.align.setObjectName("align_combo")
        self.align.setToolTip("overlaid recordings are shifted in time so that this phone "
                              "starts at the same instant as in the selected recording")
        self.align.currentIndexChanged.connect(self._on_align)
        add = QtWidgets.QPushButton("Add\u2026")
        add.setToolTip("add recordings to the session (or drop files on the window)")
        add.clicked.connect(self.open_recordings_dialog)
        remove = QtWidgets.QPushButton("Remove")
        remove.setToolTip("remove the selected recording from the session")
        remove.clicked.connect(self.remove_current_recording)
        rec_box = QtWidgets.QWidget()
        lay = QtWidgets.QVBoxLayout(rec_box)
        lay.setContentsMargins(4, 4, 4, 4)
        lay.addWidget(self.rec_list, 1)
        row = QtWidgets.QHBoxLayout()
        row.addWidget(add)
        row.addWidget(remove)
        lay.addLayout(row)
        lay.addWidget(QtWidgets.QLabel("Align overlays at phone:"))
        lay.addWidget(self.align)
        self.rec_dock = self._dock("Recordings", rec_box,
                                   QtCore.Qt.DockWidgetArea.LeftDockWidgetArea)

        # live error
        self.error_table = QtWidgets.QTableWidget(0, 4)
        self.error_table.setObjectName("error_table")
        self.error_table.setHorizontalHeaderLabels(["channel", "RMSE mm", "MAE mm", "frames"])
        self.error_table.verticalHeader().setVisible(False)
        self.error_table.setEditTriggers(QtWidgets.QAbstractItemView.EditTrigger.NoEditTriggers)
        self.error_table.horizontalHeader().setSectionResizeMode(
            QtWidgets.QHeaderView.ResizeMode.Stretch)
        self.error_table.setToolTip("error of the model (F + rest) against the selected "
                                    "recording, per channel, updated with every change")
        self.err_dock = self._dock("Error (selected recording)", self.error_table,
                                   QtCore.Qt.DockWidgetArea.LeftDockWidgetArea)

        # parameters
        self.panel = ParamPanel(self.doc)
        scroll = QtWidgets.QScrollArea()
        scroll.setWidget(self.panel)
        scroll.setWidgetResizable(True)
        scroll.setMinimumWidth(560)
        self.param_dock = self._dock("Parameters", scroll,
                                     QtCore.Qt.DockWidgetArea.RightDockWidgetArea)

        # refinement
        ref = QtWidgets.QWidget()
        g = QtWidgets.QGridLayout(ref)
        g.setContentsMargins(4, 4, 4, 4)
        self.refine_btn = QtWidgets.QPushButton("Refine (Ctrl+R)")
        self.refine_btn.setObjectName("refine_button")
        self.refine_btn.setToolTip("run the guarded refinement of the free parameters on the "
                                   "session's recordings and fit channels; the result is a "
                                   "proposal you accept or reject")
        self.cancel_btn = QtWidgets.QPushButton("Cancel")
        self.cancel_btn.setEnabled(False)
        self.cancel_btn.setToolTip("stop the running refinement (Esc)")
        self.progress = QtWidgets.QProgressBar()
        self.progress.setRange(0, 0)
        self.progress.setVisible(False)
        self.refine_status = QtWidgets.QLabel(REFINE_HINT)
        self.refine_status.setWordWrap(True)
        self.refine_status.setMinimumWidth(10)
        self.proposal_table = QtWidgets.QTableWidget(0, 5)
        self.proposal_table.setObjectName("proposal_table")
        self.proposal_table.setHorizontalHeaderLabels(
            ["channel", "recording", "RMSE before", "RMSE after", "MAE after"])
        self.proposal_table.verticalHeader().setVisible(False)
        self.proposal_table.setToolTip(
            "error of the seed (the values before the refinement) and of the proposal on the "
            "fitted channels: per recording, and pooled over them (weighted by their frames) "
            "when there are several; red: the proposal is worse there. The Error table on "
            "the left is the selected recording alone, on every channel.")
        # as tall as a few channels: Accept and Reject stay right under the numbers
        self.proposal_table.setMinimumHeight(90)
        self.proposal_table.setMaximumHeight(200)
        self.proposal_caption = QtWidgets.QLabel(
            "The proposal against the seed (the values it started from), in mm:")
        self.proposal_caption.setWordWrap(True)
        self.proposal_caption.setMinimumWidth(10)
        self.proposal_table.setEditTriggers(
            QtWidgets.QAbstractItemView.EditTrigger.NoEditTriggers)
        header = self.proposal_table.horizontalHeader()
        for col in range(5):
            header.setSectionResizeMode(
                col, QtWidgets.QHeaderView.ResizeMode.Stretch if col == 1
                else QtWidgets.QHeaderView.ResizeMode.ResizeToContents)
        self.proposal_table.setTextElideMode(QtCore.Qt.TextElideMode.ElideRight)
        self.proposal_table.setWordWrap(False)
        self.warnings = QtWidgets.QLabel("")
        self.warnings.setWordWrap(True)
        self.warnings.setStyleSheet("color: #a04000")
        self.warnings.setMinimumWidth(10)
        self.accept_btn = QtWidgets.QPushButton("Accept")
        self.accept_btn.setObjectName("accept_button")
        self.accept_btn.setToolTip("apply the proposal (dashed purple) as one undo step "
                                   "(Ctrl+Return)")
        self.reject_btn = QtWidgets.QPushButton("Reject")
        self.reject_btn.setObjectName("reject_button")
        self.reject_btn.setToolTip("discard the proposal; it is kept in the history as rejected")
        self.history = QtWidgets.QListWidget()
        self.history.setObjectName("history_list")
        self.history.setWordWrap(True)
        self.history.setAlternatingRowColors(True)
        self.history.setToolTip("refinements of this session, newest first: accepted or "
                                "rejected, the fitted channels' RMSE before\u2192after, when; "
                                "saved with the session. Undo (Ctrl+Z) takes the last one back.")
        self.history_label = QtWidgets.QLabel("History")
        g.addWidget(self.refine_btn, 0, 0)
        g.addWidget(self.cancel_btn, 0, 1)
        g.addWidget(self.progress, 0, 2)
        g.addWidget(self.refine_status, 1, 0, 1, 3)
        g.addWidget(self.proposal_caption, 2, 0, 1, 3)
        g.addWidget(self.proposal_table, 3, 0, 1, 3)
        g.addWidget(self.warnings, 4, 0, 1, 3)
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
        self.refine_btn.clicked.connect(self.start_refinement)
        self.cancel_btn.clicked.connect(self.cancel_refinement)
        self.accept_btn.clicked.connect(self.accept_proposal)
        self.reject_btn.clicked.connect(self.reject_proposal)
        self.ref_dock = self._dock("Refinement", ref, QtCore.Qt.DockWidgetArea.RightDockWidgetArea)

    def _dock(self, title: str, widget: QtWidgets.QWidget,
              area: QtCore.Qt.DockWidgetArea) -> QtWidgets.QDockWidget:
        d = QtWidgets.QDockWidget(title, self)
        d.setObjectName(f"dock_{title.split()[0].lower()}")
        d.setWidget(widget)
        self.addDockWidget(area, d)
        return d

    def _action(self, text: str, slot: Any, shortcut: Any = None, tip: str = "",
                checkable: bool = False) -> QtGui.QAction:
        a = QtGui.QAction(text, self)
        if shortcut is not None:
            a.setShortcut(QtGui.QKeySequence(shortcut))
        if tip:
            a.setToolTip(tip)
            a.setStatusTip(tip)
        a.setCheckable(checkable)
        if checkable:
            a.toggled.connect(slot)
        else:
            a.triggered.connect(lambda _checked=False: slot())
        self.addAction(a)
        return a

    def _build_actions(self) -> None:
        K = QtGui.QKeySequence.StandardKey
        self.act_open = self._action("&Open Session\u2026", self.open_session_dialog, K.Open,
                                     "open a session file")
        self.act_open_rec = self._action("Open &Recordings\u2026", self.open_recordings_dialog,
                                         "Ctrl+Shift+O", "add recording files to the session")
        self.act_save = self._action("&Save", self.save, K.Save, "save the session")
        self.act_save_as = self._action("Save &As\u2026", self.save_as, K.SaveAs,
                                        "save the session under a new name")
        self.act_import = self._action("&Import Preset\u2026", self.import_preset_dialog,
                                       "Ctrl+I", "replace the session's preset by a preset file")
        self.act_export = self._action("&Export Preset\u2026", self.export_preset_dialog,
                                       "Ctrl+Shift+E", "write the session's preset to a file")
        self.act_export_plot = self._action("Export &Plot\u2026", self.export_plot_dialog,
                                            "Ctrl+E", "save the plots as PNG or SVG")
        self.act_quit = self._action("&Quit", self.close, K.Quit)
        self.act_undo = self.doc.undo_stack.createUndoAction(self, "&Undo")
        self.act_redo = self.doc.undo_stack.createRedoAction(self, "&Redo")
        self.act_undo.setShortcut(QtGui.QKeySequence.StandardKey.Undo)
        self.act_redo.setShortcut(QtGui.QKeySequence.StandardKey.Redo)
        self.act_refine = self._action("&Refine", self.start_refinement, "Ctrl+R",
                                       "run the guarded refinement in the background")
        self.act_cancel = self._action("&Cancel Refinement", self.cancel_refinement, "Esc")
        self.act_accept = self._action("&Accept Proposal", self.accept_proposal, "Ctrl+Return")
        self.act_reject = self._action("Re&ject Proposal", self.reject_proposal,
                                       "Ctrl+Backspace")
        self.act_play = self._action("&Play / Stop Audio", self.toggle_play, "Ctrl+Space",
                                     "play the recording's audio with a moving cursor")
        self.act_targets = self._action("Show &Targets", lambda on: self.plots.set_visibility(
            targets=on), "Ctrl+T", checkable=True)
        self.act_dom = self._action("Show &Dominances (T\u00b7D)", lambda on:
                                    self.plots.set_visibility(dominance=on), "Ctrl+D",
                                    "dotted: each segment's dominance scaled by its target "
                                    "(the paper's figure 5)", checkable=True)
        self.act_rd = self._action("Show T\u00b7R\u00b7D", lambda on:
                                   self.plots.set_visibility(rd=on), "Ctrl+Shift+D",
                                   "dominance times temporal resistance, scaled by the target",
                                   checkable=True)
        for a, on in ((self.act_targets, True), (self.act_dom, True), (self.act_rd, False)):
            with QtCore.QSignalBlocker(a):
                a.setChecked(on)
        self.act_reset = self._action("&Reset Zoom", self.plots.reset_views, "Ctrl+0")
        self.act_next_rec = self._action("Next Recording", lambda: self._step_rec(1), "PgDown")
        self.act_prev_rec = self._action("Previous Recording", lambda: self._step_rec(-1),
                                         "PgUp")
        self.act_next_ph = self._action("Next Phoneme", lambda: self._step_phoneme(1), "Ctrl+]")
        self.act_prev_ph = self._action("Previous Phoneme", lambda: self._step_phoneme(-1),
                                        "Ctrl+[")
        self.act_help = self._action("&Keyboard Shortcuts", self.show_shortcuts, K.HelpContents)
        self.act_about = self._action("&About coartic", self.show_about)

    def _build_menus(self) -> None:
        mb = self.menuBar()
        f = mb.addMenu("&File")
        f.addActions([self.act_open, self.act_open_rec])
        self.recent_menu = f.addMenu("Open Recent")
        self.recent_menu.aboutToShow.connect(self._fill_recent)
        f.addSeparator()
        f.addActions([self.act_save, self.act_save_as])
        f.addSeparator()
        f.addActions([self.act_import, self.act_export, self.act_export_plot])
        f.addSeparator()
        f.addAction(self.act_quit)
        e = mb.addMenu("&Edit")
        e.addActions([self.act_undo, self.act_redo])
        v = mb.addMenu("&View")
        v.addActions([self.act_targets, self.act_dom, self.act_rd, self.act_reset])
        v.addSeparator()
        v.addActions([self.act_prev_rec, self.act_next_rec, self.act_prev_ph, self.act_next_ph])
        v.addSeparator()
        for d in (self.rec_dock, self.err_dock, self.param_dock, self.ref_dock):
            v.addAction(d.toggleViewAction())
        m = mb.addMenu("&Model")
        m.addActions([self.act_refine, self.act_cancel, self.act_accept, self.act_reject])
        a = mb.addMenu("&Audio")
        a.addAction(self.act_play)
        h = mb.addMenu("&Help")
        h.addActions([self.act_help, self.act_about])
        self.addActions([self.act_undo, self.act_redo])

    # ================================================================ document binding
    def _bind(self, doc: Document) -> None:
        self.doc = doc
        doc.changed.connect(self.plots.on_changed)
        doc.changed.connect(self._on_changed)
        doc.selectionChanged.connect(self.plots.on_selection)
        doc.selectionChanged.connect(self._show_selection)
        doc.recordingsChanged.connect(self._on_recordings)
        doc.proposalChanged.connect(self.plots.on_proposal)
        doc.proposalChanged.connect(self._show_proposal)
        doc.historyChanged.connect(self._show_history)
        doc.undo_stack.cleanChanged.connect(self._update_title)
        doc.undo_stack.indexChanged.connect(self._update_title)
        self.plots.selectRequested.connect(self._on_select_request)
        for cp in self.plots.plots.values():
            self._bind_plot(cp)
        self._fill_recordings()
        self._refresh_errors()
        self._show_proposal()
        self._show_history()
        self._update_title()
        self._update_audio()
        self._update_refine_buttons()
        if doc.problems:
            self.show_error("Some recordings could not be opened", "\n".join(doc.problems))

    def _bind_plot(self, cp: Any) -> None:
        cp.targetDragged.connect(self._on_target_dragged)
        cp.targetReleased.connect(self._on_target_released)

    def set_document(self, doc: Document) -> None:
        """Replace the open session (Open, drop)."""
        old = self.doc
        self.cancel_refinement()
        self.player.stop()
        for sig in (old.changed, old.selectionChanged, old.recordingsChanged,
                    old.proposalChanged, old.historyChanged):
            try:
                sig.disconnect()
            except (RuntimeError, TypeError):
                pass
        old.undo_stack.cleanChanged.disconnect()
        old.undo_stack.indexChanged.disconnect()
        try:
            self.plots.selectRequested.disconnect()
        except (RuntimeError, TypeError):
            pass
        self.plots.set_document(doc)
        # undo/redo actions follow the new stack
        for a in (self.act_undo, self.act_redo):
            self.removeAction(a)
        self.act_undo = doc.undo_stack.createUndoAction(self, "&Undo")
        self.act_redo = doc.undo_stack.createRedoAction(self, "&Redo")
        self.act_undo.setShortcut(QtGui.QKeySequence.StandardKey.Undo)
        self.act_redo.setShortcut(QtGui.QKeySequence.StandardKey.Redo)
        self.addActions([self.act_undo, self.act_redo])
        edit = self.menuBar().actions()[1].menu()
        edit.clear()
        edit.addActions([self.act_undo, self.act_redo])
        self.panel.bind(doc)
        self._autosaved_index = -2
        self._history_shown = None
        self.refine_status.setText(REFINE_HINT)
        self._bind(doc)
        old.deleteLater()

    # ================================================================ reactions
    def _on_changed(self, phoneme: str, channel: str) -> None:
        self._refresh_errors(None if channel == ALL else channel)

    def _on_recordings(self) -> None:
        self.plots.rebuild()
        for cp in self.plots.plots.values():
            self._bind_plot(cp)
        self._fill_recordings()
        self._refresh_errors()
        self._update_audio()
        self._update_refine_buttons()

    def _on_select_request(self, phoneme: str, channel: str) -> None:
        self.doc.select(phoneme, channel)

    def _show_selection(self, *_: Any) -> None:
        d = self.doc
        self.status.showMessage(f"selected: phoneme {d.phoneme} on channel {d.channel}", 4000)

    def _update_title(self, *_: Any) -> None:
        if not shiboken6.isValid(self) or not shiboken6.isValid(self.doc.undo_stack):
            return
        p = self.doc.path
        name = p.name if p else "untitled session"
        self.setWindowTitle(f"{name}[*] \u2014 coartic")
        self.setWindowModified(not self.doc.undo_stack.isClean())

    def is_modified(self) -> bool:
        return not self.doc.undo_stack.isClean()

    # ---- recordings list
    def _fill_recordings(self) -> None:
        d = self.doc
        with QtCore.QSignalBlocker(self.rec_list):
            self.rec_list.clear()
            for k, rec in enumerate(d.recordings):
                path = Path(str(getattr(rec, "path", f"recording {k + 1}")))
                n = len(segments_of(rec))
                dur = float(getattr(rec, "duration", 0.0) or 0.0)
                item = QtWidgets.QListWidgetItem(path.name)
                item.setToolTip(f"{path}\n{getattr(rec, 'format', '')}, "
                                f"{getattr(rec, 'rate', 0):g} Hz, {dur:.2f} s, {n} phones; "
                                f"channels {', '.join(rec.channels)}")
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

    def _on_rec_row(self, row: int) -> None:
        if row >= 0:
            self.doc.set_current(row)

    def _on_rec_item(self, item: QtWidgets.QListWidgetItem) -> None:
        row = self.rec_list.row(item)
        self.doc.set_overlay(row, item.checkState() == QtCore.Qt.CheckState.Checked)

    def _on_align(self, index: int) -> None:
        self.doc.set_align_phone(self.align.itemData(index))

    def _step_rec(self, step: int) -> None:
        n = len(self.doc.recordings)
        if n:
            self.doc.set_current((self.doc.current + step) % n)

    def _step_phoneme(self, step: int) -> None:
        phon = self.doc.phonemes()
        if phon:
            k = phon.index(self.doc.phoneme) if self.doc.phoneme in phon else -1
            self.doc.select(phoneme=phon[(k + step) % len(phon)])

    # ---- live error
    def _refresh_errors(self, channel: str | None = None) -> None:
        d = self.doc
        rec = d.recording
        chans = d.channels()
        t = self.error_table
        if t.rowCount() != len(chans) or channel is None:
            t.setRowCount(len(chans))
            for r, ch in enumerate(chans):
                t.setItem(r, 0, QtWidgets.QTableWidgetItem(ch))
                for c in (1, 2, 3):
                    t.setItem(r, c, QtWidgets.QTableWidgetItem(""))
        if rec is None:
            return
        for r, ch in enumerate(chans):
            if channel is not None and ch != channel:
                continue
            rmse, mae, n = self.channel_error(ch)
            t.item(r, 1).setText(_fmt_mm(rmse))
            t.item(r, 2).setText(_fmt_mm(mae))
            t.item(r, 3).setText(str(n))

    def channel_error(self, channel: str) -> tuple[float, float, int]:
        """Live error of a channel on the selected recording: (rmse_mm, mae_mm, n)."""
        cp = self.plots.plots.get(channel)
        if cp is not None and cp.curves is not None and cp.curves.observed is not None:
            return backend.channel_errors(cp.curves.observed, cp.curves.model)
        rec = self.doc.recording
        if rec is None or channel not in rec.channels:
            return math.nan, math.nan, 0
        from core import metrics

        e = metrics.recording_errors(self.doc.preset, rec, [channel])[channel]
        return e.rmse_mm, e.mae_mm, e.n

    # ---- target drags: live preview, one undo step on release
    def _on_target_dragged(self, channel: str, index: int, T: float, dt: float) -> None:
        cp = self.plots.plots[channel]
        ph = cp.curves.phonemes[index]
        d = self.doc
        if self._drag_old is None:
            self._drag_old = (ph, channel, d.value(ph, channel, "T"), d.value(ph, channel, "dt"))
            d.select(ph, channel)
        d.apply_params(ph, channel, {"T": T, "dt": dt})

    def _on_target_released(self, channel: str, index: int) -> None:
        if self._drag_old is None:
            return
        ph, ch, T0, dt0 = self._drag_old
        self._drag_old = None
        d = self.doc
        new = (d.value(ph, ch, "T"), d.value(ph, ch, "dt"))
        if new != (T0, dt0):
            d.undo_stack.push(MoveTarget(d, ph, ch, (T0, dt0), new))

    # ================================================================ refinement
    def _update_refine_buttons(self) -> None:
        running = self.worker is not None
        have = self.doc.proposal is not None
        usable = have and bool(getattr(self.doc.proposal, "ok", True))
        self.refine_btn.setEnabled(not running and bool(self.doc.recordings))
        self.act_refine.setEnabled(not running and bool(self.doc.recordings))
        self.cancel_btn.setEnabled(running)
        self.act_cancel.setEnabled(running)
        self.accept_btn.setEnabled(usable and not running)
        self.reject_btn.setEnabled(have and not running)
        self.act_accept.setEnabled(usable and not running)
        self.act_reject.setEnabled(have and not running)
        self.progress.setVisible(running)

    def refine_options(self) -> Any:
        """Options of the next refinement (tests and the bench may replace this)."""
        return backend.refine_options(self.doc.session)

    def start_refinement(self) -> None:
        if self.worker is not None or not self.doc.recordings:
            return
        try:
            options = self.refine_options()
        except UserError as exc:
            self.show_error("Cannot refine", str(exc))
            return
        self.doc.set_proposal(None)
        w = RefineWorker(self.doc.recordings, self.doc.preset, self.doc.session, options, self)
        w.progressed.connect(self._on_refine_progress)
        w.done.connect(self._on_refine_done)
        w.failed.connect(self._on_refine_failed)
        w.finished.connect(self._on_worker_finished)
        self.worker = w
        self._refine_t0 = time.monotonic()
        self.refine_status.setText("Refining\u2026 (the first run compiles the model, which "
                                   "takes a few seconds)")
        self._update_refine_buttons()
        w.start()

    def cancel_refinement(self) -> None:
        if self.worker is not None:
            self.worker.cancel()
            self.refine_status.setText("Cancelling\u2026")

    def _on_refine_progress(self, info: Any) -> None:
        el = time.monotonic() - self._refine_t0
        self.refine_status.setText(f"Refining\u2026 {el:.0f} s  {backend.progress_text(info)}")

    def _on_refine_done(self, result: Any) -> None:
        self.doc.set_proposal(result)
        self.refine_status.setText(backend.result_summary(result))

    def _on_refine_failed(self, message: str) -> None:
        self.refine_status.setText("The refinement failed.")
        self.show_error("Refinement failed", message)

    def _on_worker_finished(self) -> None:
        if self.worker is not None:
            self.worker.deleteLater()
        self.worker = None
        self._update_refine_buttons()

    def wait_for_refinement(self, timeout_ms: int = 120_000) -> bool:
        """Block (processing events) until the running refinement ends (tests, bench)."""
        deadline = time.monotonic() + timeout_ms / 1000
        while self.worker is not None and time.monotonic() < deadline:
            QtWidgets.QApplication.processEvents(QtCore.QEventLoop.ProcessEventsFlag.AllEvents, 50)
            time.sleep(0.01)
        return self.worker is None

    def _show_proposal(self) -> None:
        res = self.doc.proposal
        t = self.proposal_table
        self.proposal_caption.setVisible(res is not None)
        if res is None:
            t.setRowCount(0)
            self.warnings.setText("")
            self._update_refine_buttons()
            return
        rows = backend.proposal_rows_by_recording(res)
        t.setRowCount(len(rows))
        for r, (ch, rec, before, after, mae_after) in enumerate(rows):
            worse = math.isfinite(before) and math.isfinite(after) and after > before + 5e-3
            for c, text in enumerate((ch, rec, _fmt_mm(before), _fmt_mm(after),
                                      _fmt_mm(mae_after))):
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
        self._update_refine_buttons()

    def accept_proposal(self) -> None:
        res = self.doc.proposal
        if res is None or self.worker is not None or not getattr(res, "ok", True):
            return
        self.doc.undo_stack.push(DecideProposal(self.doc, res, accepted=True))
        self.doc.set_proposal(None)
        self.refine_status.setText("Proposal accepted (Ctrl+Z undoes it).")

    def reject_proposal(self) -> None:
        res = self.doc.proposal
        if res is None or self.worker is not None:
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
        shown = getattr(self, "_history_shown", None)
        if shown is not None and len(entries) < shown and self.doc.proposal is None \
                and self.worker is None:
            self.refine_status.setText("The last accept/reject was undone (Redo brings it "
                                       "back).")
        self._history_shown = len(entries)

    # ================================================================ files
    def confirm_discard(self) -> bool:
        """Ask before losing unsaved changes; True when it is fine to go on."""
        if not self.is_modified():
            return True
        ans = QtWidgets.QMessageBox.question(
            self, "Unsaved changes", "The session has unsaved changes. Save them first?",
            QtWidgets.QMessageBox.StandardButton.Save
            | QtWidgets.QMessageBox.StandardButton.Discard
            | QtWidgets.QMessageBox.StandardButton.Cancel,
            QtWidgets.QMessageBox.StandardButton.Save)
        if ans == QtWidgets.QMessageBox.StandardButton.Save:
            return self.save()
        return ans == QtWidgets.QMessageBox.StandardButton.Discard

    def open_session_dialog(self) -> None:
        start = str(self.doc.path.parent) if self.doc.path else ""
        path, _ = QtWidgets.QFileDialog.getOpenFileName(self, "Open session", start,
                                                        SESSION_FILTER)
        if path:
            self.open_session(path)

    def open_session(self, path: str | Path, *, ask_recover: bool = True) -> bool:
        """Open a session file; a bad file gives a dialog and leaves the current one as is."""
        if not self.confirm_discard():
            return False
        path = Path(path)
        source = path
        recover = autosave_path(path.resolve())
        if ask_recover and recover.exists() and path.exists() and \
                recover.stat().st_mtime > path.stat().st_mtime:
            when = time.strftime("%Y-%m-%d %H:%M", time.localtime(recover.stat().st_mtime))
            ans = QtWidgets.QMessageBox.question(
                self, "Recover unsaved changes?",
                f"{recover.name} holds changes to this session autosaved at {when}, newer than "
                "the session file (the program may have stopped before saving). Recover them?",
                QtWidgets.QMessageBox.StandardButton.Yes
                | QtWidgets.QMessageBox.StandardButton.No,
                QtWidgets.QMessageBox.StandardButton.Yes)
            if ans == QtWidgets.QMessageBox.StandardButton.Yes:
                source = recover
        try:
            doc = Document.open(source)
        except UserError as exc:
            self.show_error("Cannot open the session", str(exc))
            return False
        except Exception as exc:  # an unexpected problem must not kill the window
            self.show_error("Cannot open the session", f"{path}: {exc}")
            return False
        if source != path:
            backend.set_session_path(doc.session, path)
            doc.undo_stack.resetClean()
        self.set_document(doc)
        self.add_recent(path)
        self.status.showMessage(f"opened {path}", 5000)
        return True

    def save(self) -> bool:
        if self.doc.path is None:
            return self.save_as()
        return self._save_to(self.doc.path)

    def save_as(self) -> bool:
        start = str(self.doc.path) if self.doc.path else "session.json"
        path, _ = QtWidgets.QFileDialog.getSaveFileName(self, "Save session as", start,
                                                        SESSION_FILTER)
        if not path:
            return False
        return self._save_to(Path(path))

    def _save_to(self, path: Path) -> bool:
        try:
            backend.save_session(self.doc.session, path)
        except (UserError, OSError, ValueError) as exc:
            self.show_error("Cannot save the session", f"{path}: {exc}")
            return False
        self.doc.undo_stack.setClean()
        self.doc.pathChanged.emit()
        self._autosaved_index = self.doc.undo_stack.index()
        self._remove_autosave()
        self.add_recent(path)
        self._update_title()
        self.status.showMessage(f"saved {path}", 5000)
        return True

    def open_recordings_dialog(self) -> None:
        paths, _ = QtWidgets.QFileDialog.getOpenFileNames(self, "Open recordings", "",
                                                          RECORDING_FILTER)
        if paths:
            self.add_recordings(paths)

    def add_recordings(self, paths: list[str | Path]) -> int:
        """Add recordings to the session (one undo step each); errors go to one dialog."""
        problems: list[str] = []
        added = 0
        for p in paths:
            try:
                rec, ref = backend.detach_recording(self.doc.session, p)
            except UserError as exc:
                problems.append(str(exc))
                continue
            except Exception as exc:
                problems.append(f"{p}: {exc}")
                continue
            self.doc.undo_stack.push(AddRecording(self.doc, rec, ref))
            added += 1
        if added:
            self.doc.set_current(len(self.doc.recordings) - 1)
        if problems:
            self.show_error("Some files could not be opened as recordings"
                            if len(problems) > 1 else "Cannot open the recording",
                            "\n".join(problems))
        return added

    def remove_current_recording(self) -> None:
        if self.doc.recording is not None:
            self.doc.undo_stack.push(RemoveRecording(self.doc, self.doc.current))

    def import_preset_dialog(self) -> None:
        path, _ = QtWidgets.QFileDialog.getOpenFileName(self, "Import preset", "",
                                                        PRESET_FILTER)
        if path:
            self.import_preset(path)

    def import_preset(self, path: str | Path) -> bool:
        try:
            preset = Preset.load(path)
        except UserError as exc:
            self.show_error("Cannot import the preset", str(exc))
            return False
        self.doc.undo_stack.push(ReplacePreset(self.doc, preset, f"import preset {path}"))
        return True

    def export_preset_dialog(self) -> None:
        start = (self.doc.path.with_suffix(".preset.json").name if self.doc.path
                 else "preset.json")
        path, _ = QtWidgets.QFileDialog.getSaveFileName(self, "Export preset", start,
                                                        PRESET_FILTER)
        if path:
            self.export_preset(path)

    def export_preset(self, path: str | Path) -> bool:
        try:
            self.doc.preset.save(path)
        except (OSError, ValueError) as exc:
            self.show_error("Cannot export the preset", f"{path}: {exc}")
            return False
        self.status.showMessage(f"preset written to {path}", 5000)
        return True

    def export_plot_dialog(self) -> None:
        path, flt = QtWidgets.QFileDialog.getSaveFileName(
            self, "Export plot", "plot.png", "PNG image (*.png);;SVG drawing (*.svg)")
        if path:
            if not Path(path).suffix:
                path += ".svg" if "SVG" in flt else ".png"
            self.export_plot(path)

    def export_plot(self, path: str | Path) -> bool:
        import pyqtgraph.exporters as exporters

        path = Path(path)
        try:
            if path.suffix.lower() == ".svg":
                self._export_svg(path)
            else:
                ex = exporters.ImageExporter(self.plots.ci)
                ex.parameters()["width"] = max(1600, self.plots.width())
                ex.export(str(path))
        except Exception as exc:
            self.show_error("Cannot export the plot", f"{path}: {exc}")
            return False
        self.status.showMessage(f"plot written to {path}", 5000)
        return True

    def _export_svg(self, path: Path) -> None:
        """The plots as a vector drawing (Qt's SVG generator renders the scene as drawn)."""
        from PySide6.QtSvg import QSvgGenerator

        view = self.plots
        gen = QSvgGenerator()
        gen.setFileName(str(path))
        gen.setSize(view.viewport().size())
        gen.setViewBox(QtCore.QRect(QtCore.QPoint(0, 0), view.viewport().size()))
        gen.setTitle("coartic plot")
        painter = QtGui.QPainter()
        if not painter.begin(gen):
            raise OSError("cannot write the SVG file")
        try:
            view.render(painter)
        finally:
            painter.end()
        if not path.exists() or path.stat().st_size == 0:
            raise OSError("nothing was written")

    # ---- recent files
    def recent_files(self) -> list[str]:
        v = settings().value("recent_files", [])
        if isinstance(v, str):
            v = [v]
        return [str(x) for x in (v or [])]

    def add_recent(self, path: str | Path) -> None:
        p = str(Path(path).resolve())
        files = [p] + [f for f in self.recent_files() if f != p]
        settings().setValue("recent_files", files[:MAX_RECENT])

    def _fill_recent(self) -> None:
        self.recent_menu.clear()
        files = self.recent_files()
        for f in files:
            a = self.recent_menu.addAction(f)
            a.triggered.connect(lambda _c=False, f=f: self.open_session(f))
        if not files:
            self.recent_menu.addAction("(none)").setEnabled(False)

    def _restore_geometry(self) -> None:
        s = settings()
        geo = s.value("geometry")
        if geo is not None:
            self.restoreGeometry(geo)
        state = s.value("window_state")
        if state is not None:
            self.restoreState(state)

    # ---- autosave
    def autosave(self) -> Path | None:
        """Write the session beside itself (or to the user's data folder) if it changed."""
        if not self.is_modified() or self.doc.undo_stack.index() == self._autosaved_index:
            return None
        target = autosave_path(self.doc.path.resolve() if self.doc.path else None)
        try:
            write_json_atomic(target, backend.session_json(self.doc.session))
        except Exception as exc:  # autosave problems are reported once in the status bar
            self.status.showMessage(f"autosave failed: {exc}", 10000)
            return None
        self._autosaved_index = self.doc.undo_stack.index()
        return target

    def _remove_autosave(self) -> None:
        target = autosave_path(self.doc.path.resolve() if self.doc.path else None)
        try:
            target.unlink(missing_ok=True)
        except OSError:
            pass

    # ================================================================ audio
    def _update_audio(self) -> None:
        ok, why = self.player.can_play(self.doc.recording)
        self.act_play.setEnabled(ok)
        self.act_play.setToolTip("play the recording's audio with a moving cursor (Ctrl+Space)"
                                 if ok else f"audio playback unavailable: {why}")
        self.act_play.setStatusTip(self.act_play.toolTip())

    def toggle_play(self) -> None:
        if self.player.playing():
            self.player.stop()
            return
        try:
            self.player.play(self.doc.recording)
        except UserError as exc:
            self.show_error("Cannot play the audio", str(exc))

    def _on_play_state(self, playing: bool) -> None:
        if not playing:
            self.plots.set_cursor(None)

    # ================================================================ dialogs, events
    def show_error(self, title: str, text: str) -> QtWidgets.QMessageBox:
        """A non-blocking error dialog (the window stays alive behind it).

        ``title`` is repeated as the dialog's headline (some platforms show no window
        titles); ``text`` (which names the file and the problem) is the detail."""
        box = QtWidgets.QMessageBox(QtWidgets.QMessageBox.Icon.Warning, title, title,
                                    QtWidgets.QMessageBox.StandardButton.Ok, self)
        box.setTextFormat(QtCore.Qt.TextFormat.PlainText)
        box.setInformativeText(text)
        font = box.font()
        font.setBold(True)
        for label in box.findChildren(QtWidgets.QLabel, "qt_msgbox_label"):
            label.setFont(font)
        box.setWindowModality(QtCore.Qt.WindowModality.WindowModal)
        return self._open_message(box)

    def _open_message(self, box: QtWidgets.QMessageBox) -> QtWidgets.QMessageBox:
        """Show ``box`` without blocking, kept as ``last_message`` (tests read it)."""
        box.setAttribute(QtCore.Qt.WidgetAttribute.WA_DeleteOnClose, False)
        self.last_message = box
        box.open()
        return box

    def shortcuts_html(self) -> str:
        """Every action with a shortcut, by menu, then the mouse."""
        fmt = QtGui.QKeySequence.SequenceFormat.NativeText
        parts: list[str] = []
        listed: set[int] = set()
        for menu_action in self.menuBar().actions():
            menu = menu_action.menu()
            if menu is None:
                continue
            rows = []
            for a in menu.actions():
                if a.shortcut().isEmpty() or id(a) in listed:
                    continue
                listed.add(id(a))
                name = ("Undo" if a is self.act_undo else "Redo" if a is self.act_redo
                        else a.text().replace("&", ""))
                rows.append(f"<tr><td style='padding-right:16px'><b>"
                            f"{a.shortcut().toString(fmt)}</b></td>"
                            f"<td>{name}</td></tr>")
            if rows:
                parts.append(f"<tr><td colspan=2><i>{menu_action.text().replace('&', '')}"
                             f"</i></td></tr>" + "".join(rows))
        return ("<table>" + "".join(parts) + "</table><p><i>Mouse</i>: drag a target cross "
                "(vertical: T, horizontal: dt); click a phone band or a cross to select its "
                "phoneme; wheel zooms, right-drag scales an axis, left-drag on the background "
                "pans.</p>")

    def show_shortcuts(self) -> QtWidgets.QMessageBox:
        box = QtWidgets.QMessageBox(QtWidgets.QMessageBox.Icon.Information,
                                    "Keyboard shortcuts", self.shortcuts_html(),
                                    QtWidgets.QMessageBox.StandardButton.Ok, self)
        box.setTextFormat(QtCore.Qt.TextFormat.RichText)
        return self._open_message(box)

    def show_about(self) -> None:
        QtWidgets.QMessageBox.about(
            self, "About coartic",
            "<b>coartic</b>: tune the Cosi et al. (2002) lip coarticulation model against "
            "recorded lip movements, refine it, export presets.")

    def dragEnterEvent(self, ev: QtGui.QDragEnterEvent) -> None:  # noqa: N802 (Qt API)
        if ev.mimeData().hasUrls() and any(u.isLocalFile() for u in ev.mimeData().urls()):
            ev.acceptProposedAction()

    def dropEvent(self, ev: QtGui.QDropEvent) -> None:  # noqa: N802 (Qt API)
        paths = [u.toLocalFile() for u in ev.mimeData().urls() if u.isLocalFile()]
        ev.acceptProposedAction()
        self.open_paths(paths)

    def open_paths(self, paths: list[str | Path]) -> None:
        """Files dropped or given on the command line: a session opens, the rest are added."""
        sessions = [p for p in paths if backend.looks_like_session(p)]
        others = [p for p in paths if p not in sessions]
        if sessions:
            self.open_session(sessions[0])
        if others:
            self.add_recordings(others)

    def closeEvent(self, ev: QtGui.QCloseEvent) -> None:  # noqa: N802 (Qt API)
        if not self.confirm_discard():
            ev.ignore()
            return
        if self.worker is not None:
            self.worker.cancel()
            self.worker.wait(5000)
        self.player.stop()
        self.autosave_timer.stop()
        if not self.is_modified():
            self._remove_autosave()
        s = settings()
        s.setValue("geometry", self.saveGeometry())
        s.setValue("window_state", self.saveState())
        ev.accept()

