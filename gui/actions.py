"""Every command of the window, declared once as data: the menus, the keyboard shortcuts,
the tooltips and the shortcut help are all built from :data:`ACTIONS`.

To add a command, add an :class:`Action` row (its callback receives the window); to add a
menu, add its title to :data:`MENUS`. ``group`` separates the entries of one menu.
"""

from __future__ import annotations

from collections.abc import Callable, Mapping, Sequence
from dataclasses import dataclass
from typing import Protocol

from PySide6 import QtGui, QtWidgets

from .document import Document
from .files import Files
from .label_files import LabelFiles
from .plots import PlotStack
from .recordings_panel import RecordingsPanel
from .refine_panel import RefinePanel
from .signal_filter import edit_landmark_share, edit_signal_filter
from .tokens_view import open_tokens_view

K = QtGui.QKeySequence.StandardKey
MENUS = ("&File", "&Edit", "&View", "&Model", "&Audio", "&Help")


class Workbench(Protocol):
    """What the actions reach in the window."""

    doc: Document
    files: Files
    label_files: LabelFiles
    plots: PlotStack
    recordings: RecordingsPanel
    refinement: RefinePanel

    def close(self) -> bool: ...
    def toggle_play(self) -> None: ...
    def synthesise(self) -> object: ...
    def export_animation(self) -> object: ...
    def play(self, what: str = "visible") -> None: ...
    def undo(self, redo: bool = False) -> None: ...
    def step_phoneme(self, step: int) -> None: ...
    def show_shortcuts(self) -> QtWidgets.QMessageBox: ...
    def show_about(self) -> None: ...
    def tab_side_panels(self) -> None: ...
    def show_side_panels(self, on: bool) -> None: ...


@dataclass(frozen=True)
class Action:
    """One command: ``callback(window)``, or ``toggled(window, on)`` for a checkable one."""

    id: str
    title: str
    menu: str
    group: int = 0
    callback: Callable[[Workbench], object] | None = None
    toggled: Callable[[Workbench, bool], object] | None = None
    checked: bool = False
    shortcut: str | QtGui.QKeySequence.StandardKey | None = None
    tip: str = ""
    #: when the action can run (checked again by :meth:`ActionSet.refresh`)
    enabled: Callable[[Workbench], bool] | None = None


ACTIONS: tuple[Action, ...] = (
    Action("open", "&Open Session\u2026", "&File", 0, lambda w: w.files.open_session_dialog(),
           shortcut=K.Open, tip="open a session file"),
    Action("open_recordings", "Open &Recordings\u2026", "&File", 0,
           lambda w: w.files.open_recordings_dialog(), shortcut="Ctrl+Shift+O",
           tip="add recording files to the session"),
    Action("add_folder", "Add &Folder\u2026", "&File", 0,
           lambda w: w.files.corpus.add_folder_dialog(),
           tip="add every recording under a folder, with a role and speakers"),
    Action("open_emu", "Open E&MU Database\u2026", "&File", 0,
           lambda w: w.files.corpus.add_folder_dialog(emu=True),
           tip="add the bundles of an EMU database; its sessions name the speakers"),
    Action("relink", "Re&link\u2026", "&File", 0, lambda w: w.files.corpus.relink_dialog(),
           tip="find the session's missing recordings again under a folder (the data "
               "moved)"),
    Action("save", "&Save", "&File", 1, lambda w: w.files.save(), shortcut=K.Save,
           tip="save the session"),
    Action("save_as", "Save &As\u2026", "&File", 1, lambda w: w.files.save_as(),
           shortcut=K.SaveAs, tip="save the session under a new name"),
    Action("save_labels_as", "Save &Labels As\u2026", "&File", 1,
           lambda w: w.label_files.save_as_dialog(), shortcut="Ctrl+Shift+L",
           tip="the current recording's labels, as edited, to a TextGrid or a .lab file",
           enabled=lambda w: w.doc.recording is not None),
    Action("synthesise", "S&ynthesise from Phones\u2026", "&File", 0,
           lambda w: w.synthesise(), shortcut="Ctrl+Shift+Y",
           tip="a .pho, TextGrid or .lab file, or typed phones, as a recording without data"),
    Action("export_animation", "Export &Animation\u2026", "&File", 2,
           lambda w: w.export_animation(), shortcut="Ctrl+Shift+A",
           tip="the current recording's phones as a CSV, MPEG-4 FAP or Live Link Face file",
           enabled=lambda w: w.doc.recording is not None),
    Action("import_preset", "&Import Preset\u2026", "&File", 2,
           lambda w: w.files.import_preset_dialog(), shortcut="Ctrl+I",
           tip="replace the session's preset by a preset file"),
    Action("export_preset", "&Export Preset\u2026", "&File", 2,
           lambda w: w.files.export_preset_dialog(), shortcut="Ctrl+Shift+E",
           tip="write the session's preset to a file"),
    Action("export_plot", "Export &Plot\u2026", "&File", 2,
           lambda w: w.files.export_plot_dialog(), shortcut="Ctrl+E",
           tip="save the plots as PNG or SVG"),
    Action("quit", "&Quit", "&File", 3, lambda w: w.close(), shortcut=K.Quit),
    Action("undo", "&Undo", "&Edit", 0, lambda w: w.undo(), shortcut=K.Undo,
           enabled=lambda w: w.doc.undo_stack.canUndo()),
    Action("redo", "&Redo", "&Edit", 0, lambda w: w.undo(redo=True), shortcut=K.Redo,
           enabled=lambda w: w.doc.undo_stack.canRedo()),
    Action("insert_phone_boundary", "Insert Phone &Boundary at Cursor", "&Edit", 1,
           lambda w: w.plots.labels.insert_at_cursor("phones"), shortcut="Ctrl+B",
           tip="split the phone under the time cursor there, and name the new part",
           enabled=lambda w: w.doc.recording is not None),
    Action("insert_word_boundary", "Insert &Word Boundary at Cursor", "&Edit", 1,
           lambda w: w.plots.labels.insert_at_cursor("words"), shortcut="Ctrl+Shift+B",
           tip="split the word under the time cursor there (and the phone under it)",
           enabled=lambda w: w.doc.recording is not None),
    Action("show_targets", "Show &Targets", "&View", 0, checked=True, shortcut="Ctrl+T",
           toggled=lambda w, on: w.plots.set_visibility(targets=on)),
    Action("show_dominance", "Show &Dominances (T\u00b7D)", "&View", 0, checked=True,
           toggled=lambda w, on: w.plots.set_visibility(dominance=on), shortcut="Ctrl+D",
           tip="dotted: each segment's dominance scaled by its target (the paper's figure 5)"),
    Action("show_rd", "Show T\u00b7R\u00b7D", "&View", 0, shortcut="Ctrl+Shift+D",
           toggled=lambda w, on: w.plots.set_visibility(rd=on),
           tip="dominance times temporal resistance, scaled by the target"),
    Action("reset_zoom", "&Reset Zoom", "&View", 0, lambda w: w.plots.reset_views(),
           shortcut="Ctrl+0"),
    Action("compare_tokens", "Compare &Tokens\u2026", "&View", 3,
           lambda w: open_tokens_view(w, w.doc), shortcut="Ctrl+K",
           tip="every token of the selected phoneme (or a typed sequence) in the session, "
               "aligned, with data and model overlaid and their mean \u00b1 sd"),
    Action("show_raw", "Show Ra&w Data", "&View", 3, shortcut="Ctrl+Shift+W",
           toggled=lambda w, on: w.plots.set_raw(on),
           tip="the raw data, faint, under the filtered (Model > Signal Filter)"),
    Action("show_velocity", "Show &Velocity Lanes", "&View", 3, shortcut="Ctrl+Shift+V",
           toggled=lambda w, on: w.plots.set_lanes(v=on),
           tip="under each channel its velocity (mm/s), of the data and of the model"),
    Action("show_acceleration", "Show Acce&leration Lanes", "&View", 3,
           toggled=lambda w, on: w.plots.set_lanes(a=on),
           tip="under each channel its acceleration (mm/s\u00b2), of the data and of the model"),
    Action("show_speed", "Show Sensor &Speed Lanes", "&View", 3,
           toggled=lambda w, on: w.plots.set_lanes(speed=on),
           tip="under the channels each sensor's tangential velocity (mm/s)"),
    Action("show_landmarks", "Show &Gesture Landmarks", "&View", 3, shortcut="Ctrl+G",
           toggled=lambda w, on: w.plots.set_landmarks(on),
           tip="onset, peak velocity, maximum constriction, release and offset of the chosen "
               "phone's gesture, for data and model (MVIEW's findgest)"),
    Action("landmark_share", "Landmark &Threshold\u2026", "&View", 3,
           lambda w: edit_landmark_share(w.plots, w),
           tip="the share of peak velocity at which onset and offset are found (20 %)"),
    Action("tab_side_panels", "&Tab Side Panels", "&View", 2, lambda w: w.tab_side_panels(),
           shortcut="Ctrl+Shift+T",
           tip="every side panel as a tab, in one column on the right: the plots get the "
               "rest of the window"),
    Action("side_panels", "Show Side &Panels", "&View", 2, checked=True,
           toggled=lambda w, on: w.show_side_panels(on), shortcut="Ctrl+Shift+P",
           tip="hide the side panels (the plots take the whole window), or show them again"),
    Action("previous_recording", "Previous Recording", "&View", 1,
           lambda w: w.recordings.step(-1), shortcut="PgUp"),
    Action("next_recording", "Next Recording", "&View", 1, lambda w: w.recordings.step(1),
           shortcut="PgDown"),
    Action("previous_phoneme", "Previous Phoneme", "&View", 1, lambda w: w.step_phoneme(-1),
           shortcut="Ctrl+["),
    Action("next_phoneme", "Next Phoneme", "&View", 1, lambda w: w.step_phoneme(1),
           shortcut="Ctrl+]"),
    Action("refine", "&Refine", "&Model", 0, lambda w: w.refinement.start(), shortcut="Ctrl+R",
           tip="run the guarded refinement in the background",
           enabled=lambda w: w.refinement.can_refine()),
    Action("refine_select", "&Cross-validate", "&Model", 0,
           lambda w: w.refinement.start_selection(),
           tip="model selection: the prior's strength and what moves chosen by "
               "cross-validation over the fit recordings, then refitted on all of them",
           enabled=lambda w: w.refinement.can_select()),
    Action("signal_filter", "Signal &Filter\u2026", "&Model", 1,
           lambda w: edit_signal_filter(w.doc, w),
           tip="the session's zero-phase low-pass filter of the data (cutoff, order)"),
    Action("cancel_refinement", "&Cancel Refinement", "&Model", 0,
           lambda w: w.refinement.cancel(), shortcut="Esc",
           enabled=lambda w: w.refinement.running()),
    Action("accept", "&Accept Proposal", "&Model", 0, lambda w: w.refinement.accept(),
           shortcut="Ctrl+Return", enabled=lambda w: w.refinement.can_accept()),
    Action("reject", "Re&ject Proposal", "&Model", 0, lambda w: w.refinement.reject(),
           shortcut="Ctrl+Backspace", enabled=lambda w: w.refinement.can_reject()),
    Action("play", "&Play Visible Span / Stop", "&Audio", 0, lambda w: w.play("visible"),
           shortcut="Ctrl+Space", tip="play the span shown, the cursor moving with the sound"),
    Action("play_segment", "Play Selected &Segment", "&Audio", 0, lambda w: w.play("segment"),
           shortcut="Ctrl+Shift+Space",
           tip="play the selected phoneme's segment at the cursor (else its first one)"),
    Action("play_cursor", "Play from &Cursor", "&Audio", 0, lambda w: w.play("cursor"),
           shortcut="Ctrl+Alt+Space", tip="play from the time cursor to the end of the view"),
    Action("audio_status", "Sound: available", "&Audio", 1, enabled=lambda w: False,
           tip="whether the sound can play on this machine"),
    Action("shortcuts", "&Keyboard Shortcuts", "&Help", 0, lambda w: w.show_shortcuts(),
           shortcut=K.HelpContents),
    Action("about", "&About coartic", "&Help", 0, lambda w: w.show_about()),
)


class ActionSet:
    """The QActions of one window, by id, made from a table of :class:`Action`."""

    def __init__(self, window: Workbench, parent: QtWidgets.QWidget,
                 table: Sequence[Action] = ACTIONS) -> None:
        self.window, self.table = window, tuple(table)
        self.qactions: dict[str, QtGui.QAction] = {}
        for spec in self.table:
            self.qactions[spec.id] = self._make(spec, parent)
        self.refresh()

    def _make(self, spec: Action, parent: QtWidgets.QWidget) -> QtGui.QAction:
        a = QtGui.QAction(spec.title, parent)
        if spec.shortcut is not None:
            a.setShortcut(QtGui.QKeySequence(spec.shortcut))
        if spec.tip:
            a.setToolTip(spec.tip)
            a.setStatusTip(spec.tip)
        if spec.toggled is not None:
            toggled = spec.toggled
            a.setCheckable(True)
            a.setChecked(spec.checked)
            a.toggled.connect(lambda on: toggled(self.window, on))
        elif spec.callback is not None:
            callback = spec.callback
            a.triggered.connect(lambda _checked=False: callback(self.window))
        parent.addAction(a)  # the shortcut works wherever the focus is in the window
        return a

    def __getitem__(self, action_id: str) -> QtGui.QAction:
        return self.qactions[action_id]

    def refresh(self) -> None:
        """Enable each action whose ``enabled`` rule holds now."""
        for spec in self.table:
            if spec.enabled is not None:
                self.qactions[spec.id].setEnabled(spec.enabled(self.window))

    def build_menus(self, bar: QtWidgets.QMenuBar, extra: Mapping[
            tuple[str, int], Sequence[QtGui.QAction | QtWidgets.QMenu]] | None = None,
                    ) -> dict[str, QtWidgets.QMenu]:
        """The menus of :data:`MENUS`, each the table's actions by group; ``extra`` items
        (a submenu, the docks' toggles) go at the end of their (menu, group)."""
        extra = extra or {}
        menus: dict[str, QtWidgets.QMenu] = {}
        for title in MENUS:
            menu = bar.addMenu(title)
            menus[title] = menu
            groups = sorted({s.group for s in self.table if s.menu == title}
                            | {g for (m, g) in extra if m == title})
            for k, group in enumerate(groups):
                if k:
                    menu.addSeparator()
                for spec in self.table:
                    if spec.menu == title and spec.group == group:
                        menu.addAction(self.qactions[spec.id])
                for item in extra.get((title, group), ()):
                    if isinstance(item, QtWidgets.QMenu):
                        menu.addMenu(item)
                    else:
                        menu.addAction(item)
        return menus

    def shortcuts_html(self) -> str:
        """Every action with a shortcut, by menu, then the mouse."""
        fmt = QtGui.QKeySequence.SequenceFormat.NativeText
        parts: list[str] = []
        for title in MENUS:
            rows = [f"<tr><td style='padding-right:16px'><b>"
                    f"{self.qactions[s.id].shortcut().toString(fmt)}</b></td>"
                    f"<td>{s.title.replace('&', '')}</td></tr>"
                    for s in self.table
                    if s.menu == title and not self.qactions[s.id].shortcut().isEmpty()]
            if rows:
                parts.append(f"<tr><td colspan=2><i>{title.replace('&', '')}</i></td></tr>"
                             + "".join(rows))
        return ("<table>" + "".join(parts) + "</table><p><i>Mouse</i>: drag a target cross "
                "(vertical: T, horizontal: dt); click a phone band or a cross to select its "
                "phoneme and move the time cursor (drag the red line too); double-click a phone "
                "to zoom to it and its neighbours; wheel zooms the time, Ctrl+wheel the "
                "values; Shift+drag zooms to a rubber band; left-drag on the background "
                "pans. On the tiers: drag a boundary (Shift: no snapping), double-click a "
                "segment to rename it, right-click to insert, delete or split.</p>")


def follow_undo_stack(actions: ActionSet, stack: QtGui.QUndoStack) -> None:
    """Undo and Redo name the step they take back or again, and are enabled when there is
    one (what ``QUndoStack.createUndoAction`` does, for the table's actions)."""
    undo, redo = actions["undo"], actions["redo"]
    stack.undoTextChanged.connect(lambda t: undo.setText(f"&Undo {t}".strip()))
    stack.redoTextChanged.connect(lambda t: redo.setText(f"&Redo {t}".strip()))
    stack.canUndoChanged.connect(undo.setEnabled)
    stack.canRedoChanged.connect(redo.setEnabled)
