"""The main window: it assembles the panels around one :class:`Document` and builds its
menus from the action table (:mod:`gui.actions`).

Where things live: the plots (:mod:`gui.plots`), the Parameters panel
(:mod:`gui.param_panel`), the Recordings panel (:mod:`gui.recordings_panel`), the Error
table (:mod:`gui.error_panel`), the Refinement panel (:mod:`gui.refine_panel`), files
(:mod:`gui.files`), dialogs and the status line (:mod:`gui.messages`). The window keeps one
document for its whole life; opening a session resets it in place.
"""

from __future__ import annotations

from pathlib import Path

import shiboken6
from PySide6 import QtCore, QtGui, QtWidgets

from core.errors import UserError
from core.session import Session

from . import audio
from .actions import ActionSet, follow_undo_stack
from .cursor import CursorReadout
from .document import Document
from .error_panel import ErrorPanel
from .export_dialog import ExportDialog, open_export_dialog
from .files import Files
from .label_files import LabelFiles
from .main_thread import collect_garbage_on_the_main_thread
from .messages import Messages
from .mouth_preview import MouthPreview
from .param_panel import ParamPanel
from .param_table import ParamTable, ParamTablePane
from .plot_items import KEY_HTML
from .plots import PlotStack
from .recordings_panel import RecordingsPanel
from .refine_panel import RefinePanel
from .synth_dialog import SynthDialog, open_synth_dialog
from .tokens_view import offer_tokens_of_phoneme
from .user_settings import settings

_LEFT = QtCore.Qt.DockWidgetArea.LeftDockWidgetArea
_RIGHT = QtCore.Qt.DockWidgetArea.RightDockWidgetArea
#: a window narrower than this, with no layout of the user's, opens with its side panels as
#: tabs in one column (a 1366 x 768 laptop), wider ones with a column on each side
COMPACT_BELOW_PX = 1500
#: the tabbed layout folds the refinement settings in a window lower than this
FOLD_SETTINGS_BELOW_PX = 900


class MainWindow(QtWidgets.QMainWindow):
    """The tuning workbench around one :class:`Document`.

    ``autosave``: write the session beside itself every 30 s while it has changes.
    ``interactive=False`` (a screenshot, the benchmark): no question is ever asked, and no
    autosave is written or deleted.
    """

    def __init__(self, doc: Document | None = None, *, autosave: bool = True,
                 interactive: bool = True) -> None:
        super().__init__()
        collect_garbage_on_the_main_thread()
        self.setAcceptDrops(True)
        self.setWindowIcon(self.style().standardIcon(
            QtWidgets.QStyle.StandardPixmap.SP_FileDialogContentsView))
        self.doc = doc if doc is not None else Document(Session.new())
        self.doc.setParent(self)
        self.messages = Messages(self, self.doc)
        self.player = audio.AudioPlayer(self)
        self.clock = audio.PlaybackClock(self.doc, self.player)
        self.plots = PlotStack(self.doc)
        self.readout = CursorReadout(self.doc, lambda: {
            ch: cp.curves.model for ch, cp in self.plots.plots.items() if cp.curves is not None})
        self.files = Files(self, self.doc, self.messages, self.plots, autosave=autosave,
                           interactive=interactive)
        self.label_files = LabelFiles(self, self.doc, self.messages)
        self.setCentralWidget(self._central())
        self.recordings = RecordingsPanel(self.doc)
        self.recordings.addRequested.connect(self.files.open_recordings_dialog)
        self.errors = ErrorPanel(self.doc, self.plots)
        self.error_table = self.errors.table
        self.panel = ParamPanel(self.doc)
        offer_tokens_of_phoneme(self.panel.phoneme, self, self.doc)
        self.refinement = RefinePanel(self.doc, self.messages)
        self.mouth = MouthPreview(self.doc)
        self.param_table = ParamTable(self.doc)
        docks = [self._dock("Recordings", self.recordings, _LEFT),
                 self._dock("Error", self.errors, _LEFT),
                 self._dock("Parameters", self._scrolled(self.panel), _RIGHT),
                 self._dock("Refinement", self.refinement, _RIGHT),
                 self._dock("Mouth preview", self.mouth, _LEFT),
                 self._dock("Table of parameters", ParamTablePane(self.param_table), _RIGHT)]
        self.tabifyDockWidget(docks[2], docks[5])
        docks[2].raise_()
        #: the side panels by their first word (recordings, error, parameters, ...)
        self.docks = {d.objectName().removeprefix("dock_"): d for d in docks}
        self._hidden_docks: list[QtWidgets.QDockWidget] = []
        self.action_set = ActionSet(self, self)
        follow_undo_stack(self.action_set, self.doc.undo_stack)
        self.recent_menu = QtWidgets.QMenu("Open Recent", self)
        self.recent_menu.aboutToShow.connect(lambda: self.files.fill_recent(self.recent_menu))
        self.menus = self.action_set.build_menus(self.menuBar(), {
            ("&File", 0): [self.recent_menu],
            ("&View", 2): [d.toggleViewAction() for d in docks]})
        self.status = self.statusBar()
        self._connect()
        room = self.screen().availableGeometry() if self.screen() is not None else None
        self.resize(min(1500, room.width()) if room else 1500,
                    min(950, room.height()) if room else 950)  # a laptop's screen: less
        # the Error dock shows every channel of both tables; the saved layout wins over this
        self.resizeDocks([docks[0], docks[1], docks[4]], [330, 360, 260],
                         QtCore.Qt.Orientation.Vertical)
        self._side_docks = [docks[0], docks[2]]
        self._restore_geometry()

    # ================================================================ construction
    def _central(self) -> QtWidgets.QWidget:
        central = QtWidgets.QWidget()
        cl = QtWidgets.QVBoxLayout(central)
        cl.setContentsMargins(0, 0, 0, 0)
        cl.setSpacing(0)
        key = QtWidgets.QLabel(KEY_HTML)
        key.setWordWrap(True)
        key.setStyleSheet("background: white; padding: 3px 8px; font-size: 9pt")
        key.setToolTip("Click a phone band or a cross to select that phoneme; drag a cross "
                       "to move its target. Wheel: zoom; drag the background: pan; Ctrl+0: "
                       "reset the zoom.")
        cl.addWidget(key)
        cl.addWidget(self.readout)
        cl.addWidget(self.plots.area, 1)  # the plots, scrolled where the window is low
        return central

    @staticmethod
    def _scrolled(widget: QtWidgets.QWidget) -> QtWidgets.QScrollArea:
        scroll = QtWidgets.QScrollArea()
        scroll.setWidget(widget)
        scroll.setWidgetResizable(True)
        # as wide as the widget needs (no sideways scrolling), and no wider
        bar = scroll.style().pixelMetric(QtWidgets.QStyle.PixelMetric.PM_ScrollBarExtent)
        scroll.setMinimumWidth(widget.minimumSizeHint().width() + bar + 2 * scroll.frameWidth())
        return scroll

    def _dock(self, title: str, widget: QtWidgets.QWidget,
              area: QtCore.Qt.DockWidgetArea) -> QtWidgets.QDockWidget:
        d = QtWidgets.QDockWidget(title, self)
        d.setObjectName(f"dock_{title.split()[0].lower()}")
        d.setWidget(widget)
        self.addDockWidget(area, d)
        return d

    def _connect(self) -> None:
        doc = self.doc
        doc.selectionChanged.connect(self._show_selection)
        doc.recordingsChanged.connect(self._update_audio)
        doc.recordingsChanged.connect(self.action_set.refresh)
        doc.aboutToReset.connect(self.clock.stop)
        self.panel.refused.connect(lambda why: self.status.showMessage(f"not set: {why}", 8000))
        self.param_table.refused.connect(lambda why: self.status.showMessage(why, 15000))
        self.plots.labels.message.connect(lambda text: self.status.showMessage(text, 10000))
        doc.pathChanged.connect(self._update_title)
        doc.undo_stack.cleanChanged.connect(self._update_title)
        doc.undo_stack.indexChanged.connect(self._update_title)
        self.refinement.stateChanged.connect(self.action_set.refresh)
        self.plots.landmarksChanged.connect(lambda text: self.status.showMessage(text, 20000))
        doc.lockChanged.connect(self._show_lock)
        self.clock.stateChanged.connect(lambda _on: self.action_set.refresh())
        self.readout.refresh()
        self._update_title()
        self._update_audio()
        self.action_set.refresh()

    def _restore_geometry(self) -> None:
        s = settings()
        geo = s.value("geometry")
        if geo is not None:
            self.restoreGeometry(geo)
        state = s.value("window_state")
        self._laid_out = state is not None and self.restoreState(state)
        if self._laid_out and not any(d.toggleViewAction().isChecked()
                                      for d in self.docks.values()):
            self._hidden_docks = list(self.docks.values())  # hidden when the window closed
            with QtCore.QSignalBlocker(self.action_set["side_panels"]):
                self.action_set["side_panels"].setChecked(False)

    def showEvent(self, ev: QtGui.QShowEvent) -> None:  # noqa: N802 (Qt API)
        super().showEvent(ev)
        if not self._laid_out:  # no layout of the user's: the width goes to the plots
            self._laid_out = True
            if self.width() < COMPACT_BELOW_PX:  # a laptop: the panels as tabs on one side
                self.tab_side_panels()
            else:
                QtCore.QTimer.singleShot(0, self, lambda: self.resizeDocks(
                    self._side_docks, [340, 500], QtCore.Qt.Orientation.Horizontal))

    # ================================================================ side panels
    def tab_side_panels(self) -> None:
        """Every side panel as a tab in one column on the right: the editing ones
        (Parameters, Table of parameters, Recordings) above the judging ones (Refinement,
        Error, Mouth preview). The plots get the rest of the window's width; a panel the
        user closed takes its place there but stays closed."""
        self.show_side_panels(True)
        closed = [d for d in self.docks.values() if not d.toggleViewAction().isChecked()]
        top = [self.docks[k] for k in ("parameters", "table", "recordings")]
        bottom = [self.docks[k] for k in ("refinement", "error", "mouth")]
        for d in (*top, *bottom):
            d.setFloating(False)
            d.show()
        self.addDockWidget(_RIGHT, top[0])
        self.splitDockWidget(top[0], bottom[0], QtCore.Qt.Orientation.Vertical)
        for group in (top, bottom):
            for d in group[1:]:
                self.tabifyDockWidget(group[0], d)
            group[0].raise_()
        # the Parameters panel (the one a user tunes with) gets room for its rows; on a low
        # screen the Refinement panel's settings fold (its Settings button unfolds them)
        if self.height() < FOLD_SETTINGS_BELOW_PX:
            self.refinement.settings_btn.setChecked(False)
        low = min(max(bottom[0].minimumSizeHint().height(), self.height() * 2 // 5),
                  self.height() - 240)
        self.resizeDocks([top[0], bottom[0]], [self.height() - low, low],
                         QtCore.Qt.Orientation.Vertical)
        self.resizeDocks([top[0]], [top[0].minimumSizeHint().width()],
                         QtCore.Qt.Orientation.Horizontal)
        for d in closed:
            d.hide()

    def show_side_panels(self, on: bool) -> None:
        """Hide every side panel (the plots take the whole window), or show again those
        that were shown (every one if none is open)."""
        action = self.action_set["side_panels"]
        if action.isChecked() != on:
            with QtCore.QSignalBlocker(action):
                action.setChecked(on)
        if on:
            closed = not any(d.toggleViewAction().isChecked() for d in self.docks.values())
            for d in self._hidden_docks or (list(self.docks.values()) if closed else []):
                d.show()  # none hidden here and none open: every panel
            self._hidden_docks = []
        else:
            shown = [d for d in self.docks.values() if d.toggleViewAction().isChecked()]
            self._hidden_docks += shown
            for d in shown:
                d.hide()

    # ================================================================ reactions
    def _show_selection(self, phoneme: str, channel: str) -> None:
        marks = self.plots.landmarks_message
        self.status.showMessage(f"selected: phoneme {phoneme} on channel {channel}"
                                + (f"; {marks}" if marks else ""), 20000 if marks else 4000)

    def _show_lock(self, locked: bool) -> None:
        if locked:
            self.status.showMessage("The parameters are locked while the refinement runs on "
                                    "them: wait for its proposal, or Cancel (Esc).")
        else:
            self.status.clearMessage()

    def undo(self, redo: bool = False) -> None:
        """The document's undo (or redo); not while a refinement runs on the values."""
        if self.doc.locked:
            self._show_lock(True)
            return
        (self.doc.undo_stack.redo if redo else self.doc.undo_stack.undo)()

    def _update_title(self) -> None:
        if not shiboken6.isValid(self):  # the document outlives a window being destroyed
            return
        p = self.doc.path
        name = p.name if p else "untitled session"
        self.setWindowTitle(f"{name}[*] \u2014 coartic")
        self.setWindowModified(self.files.is_modified())

    def step_phoneme(self, step: int) -> None:
        phon = self.doc.phonemes()
        if phon:
            k = phon.index(self.doc.phoneme) if self.doc.phoneme in phon else -1
            self.doc.select(phoneme=phon[(k + step) % len(phon)])

    # ================================================================ audio
    def _update_audio(self) -> None:
        """The Audio menu says whether the sound can play, and why not in words."""
        why = self.clock.why_silent()
        status = self.action_set["audio_status"]
        status.setText("Sound: available" if not why else
                       f"Sound unavailable: {why} — the cursor plays without sound")
        status.setToolTip(status.text())
        for key in ("play", "play_segment", "play_cursor"):
            a = self.action_set[key]
            a.setStatusTip(a.toolTip() if not why else f"{a.toolTip()} (silent: {why})")

    def selected_segment(self) -> tuple[float, float] | None:
        """The segment of the selected phoneme at the cursor, else its first one."""
        rec, doc = self.doc.recording, self.doc
        if rec is None:
            return None
        mine = [s for s in rec.phones if doc.preset.name_of(s.label) == doc.phoneme]
        seg = next((s for s in mine if s.start <= doc.cursor_time < s.end),
                   mine[0] if mine else None)
        return None if seg is None else (float(seg.start), float(seg.end))

    def play(self, what: str = "visible") -> None:
        """Play the visible span, the selected segment or from the cursor; again: stop."""
        if self.clock.playing():
            self.clock.stop()
            return
        rec = self.doc.recording
        if rec is None:
            return
        if what == "segment":
            span = self.selected_segment()
        elif what == "cursor":
            span = (self.doc.cursor_time, min(self.plots.visible_span()[1], float(rec.end)))
            if span[1] <= span[0]:
                span = (self.doc.cursor_time, float(rec.end))
        else:
            x0, x1 = self.plots.visible_span()
            span = (max(x0, float(rec.t0)), min(x1, float(rec.end)))
        if span is None:
            return
        try:
            self.clock.play(*span)
        except UserError as exc:
            self.messages.error("Cannot play the audio", str(exc))

    def toggle_play(self) -> None:
        self.play("visible")

    # ================================================================ dialogs, events
    def synthesise(self) -> SynthDialog:
        """*File -> Synthesise from phones...* (the dialog is returned open)."""
        start = self.files.default_start()
        return open_synth_dialog(self, self.doc, self.messages,
                                 start=self.files.start_from_default_preset,
                                 preset=start[0] if start is not None else None)

    def export_animation(self) -> ExportDialog:
        """*File -> Export animation...* (the dialog is returned open)."""
        return open_export_dialog(self, self.doc, self.messages)

    def open_session(self, path: str | Path) -> bool:
        """Open a session file (see :meth:`Files.open_session`)."""
        return self.files.open_session(path)

    def open_paths(self, paths: list[str | Path]) -> None:
        self.files.open_paths(paths)

    def show_error(self, title: str, text: str) -> QtWidgets.QMessageBox:
        return self.messages.error(title, text)

    def show_shortcuts(self) -> QtWidgets.QMessageBox:
        return self.messages.info("Keyboard shortcuts", self.action_set.shortcuts_html())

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
        self.files.open_paths(paths)

    def closeEvent(self, ev: QtGui.QCloseEvent) -> None:  # noqa: N802 (Qt API)
        if not self.files.confirm_discard():
            ev.ignore()
            return
        self.refinement.shut_down()
        self.clock.stop()
        self.files.close()
        s = settings()
        s.setValue("geometry", self.saveGeometry())
        s.setValue("window_state", self.saveState())
        ev.accept()
