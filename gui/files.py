"""The window's files: sessions (open, save, save as, autosave, recovery, recent files),
recordings added from files, presets imported and exported, plots exported.

Every problem with a file goes to one non-blocking dialog naming the file; the session being
edited is kept. A non-interactive window (``--screenshot``, the benchmark) never asks a
question, never writes an autosave and never deletes one.
"""

from __future__ import annotations

import sys
import time
from pathlib import Path

from PySide6 import QtCore, QtWidgets

from core.bounds import outside_bounds
from core.errors import UserError
from core.files import DEFAULT_PRESET, bundled
from core.jsonio import write_json_atomic
from core.preset import Preset
from core.session import Session
from core.session import export_preset as session_preset

from .commands import AddRecording, ReplacePreset
from .corpus_files import CorpusFiles
from .document import Document
from .messages import Messages
from .plot_export import export_figure
from .plots import PlotStack
from .user_settings import settings

MAX_RECENT = 8
AUTOSAVE_MS = 30_000
SESSION_FILTER = "coartic sessions (*.json);;All files (*)"
PRESET_FILTER = "coartic presets (*.json);;All files (*)"
RECORDING_FILTER = ("Recordings (*.mat *.json *.ema *.pos *.lab *.TextGrid *.c3d *.csv *.wav);;"
                    "All files (*)")
_BUTTON = QtWidgets.QMessageBox.StandardButton


def autosave_path(session_path: Path | None) -> Path:
    """Beside the session (``<name>.autosave.json``), or in the user's data folder."""
    if session_path is not None:
        session_path = session_path.resolve()
        return session_path.with_name(session_path.stem + ".autosave.json")
    base = QtCore.QStandardPaths.writableLocation(
        QtCore.QStandardPaths.StandardLocation.AppLocalDataLocation)
    return Path(base or Path.home() / ".coartic") / "unsaved.autosave.json"


def newer_autosave(path: Path) -> Path | None:
    """The autosave of the session file ``path`` when it is newer than the file."""
    recover = autosave_path(path)
    if recover.exists() and path.exists() and recover.stat().st_mtime > path.stat().st_mtime:
        return recover
    return None


def _looks_like_session(path: str | Path) -> bool:
    """Whether a dropped or opened ``.json`` file is a session (not a recording bundle)."""
    p = Path(path)
    if p.suffix.lower() != ".json":
        return False
    try:
        with p.open("r", encoding="utf-8") as fh:
            head = fh.read(4096)
    except OSError:
        return False
    except ValueError:  # not UTF-8 text: opened as a session, whose reader says what is wrong
        return True
    return '"schema_version"' in head or '"coartic-session"' in head


class Files(QtCore.QObject):
    """File operations of one window on its document."""

    def __init__(self, window: QtWidgets.QMainWindow, doc: Document, messages: Messages,
                 plots: PlotStack, *, autosave: bool = True, interactive: bool = True) -> None:
        super().__init__(window)
        self.window, self.doc, self.messages, self.plots = window, doc, messages, plots
        self.interactive = interactive
        self._autosaved_index = -2
        doc.aboutToReset.connect(self._forget_autosave)
        self.autosave_timer = QtCore.QTimer(self)
        self.autosave_timer.setInterval(AUTOSAVE_MS)
        self.autosave_timer.timeout.connect(self.autosave)
        if autosave and interactive:
            self.autosave_timer.start()
        self.corpus = CorpusFiles(self)

    def is_modified(self) -> bool:
        return not self.doc.undo_stack.isClean()

    def _forget_autosave(self) -> None:
        self._autosaved_index = -2

    # ---- sessions
    def confirm_discard(self) -> bool:
        """Ask before losing unsaved changes; True when it is fine to go on."""
        if not self.is_modified() or not self.interactive:
            return True
        ans = QtWidgets.QMessageBox.question(
            self.window, "Unsaved changes", "The session has unsaved changes. Save them first?",
            _BUTTON.Save | _BUTTON.Discard | _BUTTON.Cancel, _BUTTON.Save)
        if ans == _BUTTON.Save:
            return self.save()
        return ans == _BUTTON.Discard

    def open_session_dialog(self) -> None:
        start = str(self.doc.path.parent) if self.doc.path else ""
        path, _ = QtWidgets.QFileDialog.getOpenFileName(self.window, "Open session", start,
                                                        SESSION_FILTER)
        if path:
            self.open_session(path)

    def _recover_from(self, path: Path) -> Path | None:
        """The autosave to open instead of ``path``, if the user wants it.

        Not interactive: a newer autosave is left as it is and a note says so."""
        recover = newer_autosave(path)
        if recover is None:
            return None
        when = time.strftime("%Y-%m-%d %H:%M", time.localtime(recover.stat().st_mtime))
        if not self.interactive:
            print(f"note: {recover} holds changes to {path.name} autosaved at {when}, newer "
                  "than the session file; left as it is (open the session in the window to "
                  "recover them)", file=sys.stderr)
            return None
        ans = QtWidgets.QMessageBox.question(
            self.window, "Recover unsaved changes?",
            f"{recover.name} holds changes to this session autosaved at {when}, newer than "
            "the session file (the program may have stopped before saving). Recover them?",
            _BUTTON.Yes | _BUTTON.No, _BUTTON.Yes)
        return recover if ans == _BUTTON.Yes else None

    def open_session(self, path: str | Path) -> bool:
        """Open a session file; a bad file gives a dialog and leaves the current one as is."""
        if self.corpus.loads.running():
            self.messages.status("recordings are being loaded: wait, or Cancel it", 8000)
            return False
        if not self.confirm_discard():
            return False
        path = Path(path)
        recover = self._recover_from(path)
        try:
            session = Session.load(path if recover is None else recover)
            if self.corpus.open_in_background(session, path, recover is not None):
                return True  # the session opens when its recordings are read
            self.doc.adopt(session, *session.load_all(),
                           as_path=None if recover is None else path)
        except UserError as exc:
            self.messages.error("Cannot open the session", str(exc))
            return False
        except Exception as exc:  # an unexpected problem must not kill the window
            self.messages.error("Cannot open the session", f"{path}: {exc}")
            return False
        self.opened(path)
        return True

    def opened(self, path: Path) -> None:
        """A session file was opened: a recent file, the status line, its problems."""
        self.add_recent(path)
        self.messages.status(f"opened {path}")
        if self.doc.problems:
            self.corpus.show_problems("Some recordings could not be opened", self.doc.problems)

    def save(self) -> bool:
        if self.doc.path is None:
            return self.save_as()
        return self.save_to(self.doc.path)

    def save_as(self) -> bool:
        start = str(self.doc.path) if self.doc.path else "session.json"
        path, _ = QtWidgets.QFileDialog.getSaveFileName(self.window, "Save session as", start,
                                                        SESSION_FILTER)
        if not path:
            return False
        return self.save_to(Path(path))

    def save_to(self, path: Path) -> bool:
        """Save the session as ``path``; the autosaves of its old and new names go."""
        old = self.doc.path
        try:
            self.doc.session.save(path)
        except (UserError, OSError, ValueError) as exc:
            self.messages.error("Cannot save the session", f"{path}: {exc}")
            return False
        self.doc.undo_stack.setClean()
        self.doc.pathChanged.emit()
        self._autosaved_index = self.doc.undo_stack.index()
        self._remove_autosave(old)
        self._remove_autosave(path)
        self.add_recent(path)
        self.messages.status(f"saved {path}")
        return True

    # ---- recordings
    def open_recordings_dialog(self) -> None:
        paths, _ = QtWidgets.QFileDialog.getOpenFileNames(self.window, "Open recordings", "",
                                                          RECORDING_FILTER)
        if paths:
            self.add_recordings(paths)

    def default_start(self) -> tuple[Preset | None, str] | None:
        """What a session without recordings and without values (every target 0 mm: a
        straight line) starts from: the bundled default preset, as the demo does, and what the
        status line says of it (the preset is None when it cannot be read). None when the
        session keeps its own values."""
        if self.doc.session.recordings or self.doc.preset.phonemes:
            return None
        path = bundled(DEFAULT_PRESET)
        try:
            preset = Preset.load(path)
        except UserError as exc:  # no bundled preset: the recording opens on the defaults
            return None, f"the default preset could not be read ({exc}): every target is 0 mm"
        return preset, (f"started from the bundled default preset {path.name} (phonetic rules "
                        "of thumb, not fitted); File \u2192 Import Preset replaces it")

    def start_from_default_preset(self) -> tuple[str, bool] | None:
        """Take :meth:`default_start`'s preset as one undo step (before a first recording is
        read: the preset's label map reads its labels). Returns what the status line says
        and whether the step was pushed, or None when the session keeps its own values."""
        start = self.default_start()
        if start is None:
            return None
        preset, said = start
        if preset is not None:
            self.doc.undo_stack.push(ReplacePreset(
                self.doc, preset, f"start from the default preset {DEFAULT_PRESET}"))
        return said, preset is not None

    def add_recordings(self, paths: list[str | Path]) -> int:
        """Add recordings to the session (one undo step each); errors go to one dialog. A
        session without values first takes the default preset
        (:meth:`start_from_default_preset`)."""
        problems: list[str] = []
        added = 0
        started = self.start_from_default_preset() if paths else None
        for p in paths:
            try:
                ref, rec = self.doc.session.open_recording(p)
            except UserError as exc:
                problems.append(str(exc))
                continue
            except Exception as exc:
                problems.append(f"{p}: {exc}")
                continue
            self.doc.undo_stack.push(AddRecording(self.doc, ref, rec))
            added += 1
        if added:
            self.doc.set_current(len(self.doc.recordings) - 1)
            if started is not None:
                self.messages.status(f"{self.doc.recording.path.name}: {started[0]}", 15000)
        elif started is not None and started[1]:
            self.doc.undo_stack.undo()  # nothing was added: the session stays as it was
        if problems:
            self.messages.error("Some files could not be opened as recordings"
                                if len(problems) > 1 else "Cannot open the recording",
                                "\n".join(problems))
        return added

    def open_paths(self, paths: list[str | Path]) -> None:
        """Files dropped or given on the command line: a session opens, a folder is added as
        *Add Folder…* adds it (one at a time), the rest are added."""
        sessions = [p for p in paths if _looks_like_session(p)]
        folders = [p for p in paths if Path(p).is_dir()]
        others = [p for p in paths if p not in sessions and p not in folders]
        if sessions:
            self.open_session(sessions[0])
        if others:
            self.add_recordings(others)
        if folders and self.corpus.add_folder(folders[0]) and len(folders) > 1:
            self.messages.status(f"one folder at a time: {Path(folders[0]).name} is being "
                                 "added, drop the others when it is done", 10000)

    # ---- presets
    def import_preset_dialog(self) -> None:
        path, _ = QtWidgets.QFileDialog.getOpenFileName(self.window, "Import preset", "",
                                                        PRESET_FILTER)
        if path:
            self.import_preset(path)

    def import_preset(self, path: str | Path) -> bool:
        try:
            preset = Preset.load(path)
        except UserError as exc:
            self.messages.error("Cannot import the preset", str(exc))
            return False
        self.doc.undo_stack.push(ReplacePreset(self.doc, preset, f"import preset {path}"))
        return True

    def export_preset_dialog(self) -> None:
        start = (self.doc.path.with_suffix(".preset.json").name if self.doc.path
                 else "preset.json")
        path, _ = QtWidgets.QFileDialog.getSaveFileName(self.window, "Export preset", start,
                                                        PRESET_FILTER)
        if path:
            self.export_preset(path)

    def export_preset(self, path: str | Path) -> bool:
        """The session's current values as a preset file, with the provenance that
        ``coartic export`` writes (:func:`core.session.export_preset`). Values outside their
        bounds are named first, and written only if the user goes on (a non-interactive
        window writes them and says so); False when nothing was written (yet)."""
        outside = outside_bounds(self.doc.session.preset, self.doc.session.bound)
        if outside and self.interactive:
            listed = "\n".join(outside[:12]) + (
                f"\n... and {len(outside) - 12} more" if len(outside) > 12 else "")
            self.messages.ask(
                "Values outside their bounds", f"The preset for {path} would carry "
                f"{len(outside)} value(s) outside their bounds, which no refinement of "
                f"this session would give:\n{listed}", "Export Anyway",
                lambda: self.write_preset(path, outside))
            return False
        return self.write_preset(path, outside)

    def write_preset(self, path: str | Path, outside: list[str] | None = None) -> bool:
        """Write the preset file (see :meth:`export_preset`)."""
        try:
            session_preset(self.doc.session).save(path)
        except UserError as exc:
            self.messages.error("Cannot export the preset", str(exc))
            return False
        except (OSError, ValueError) as exc:
            self.messages.error("Cannot export the preset", f"{path}: {exc}")
            return False
        self.messages.status(f"preset written to {path}" + (
            f" with {len(outside)} value(s) outside their bounds ({outside[0]}"
            + (", ..." if len(outside) > 1 else "") + ")" if outside else ""), 10000)
        return True

    # ---- plots
    def export_plot_dialog(self) -> None:
        path, flt = QtWidgets.QFileDialog.getSaveFileName(
            self.window, "Export plot", "plot.svg",
            "SVG drawing (*.svg);;PDF document (*.pdf);;PNG image (*.png)")
        if path:
            if not Path(path).suffix:
                path += ".pdf" if "PDF" in flt else ".png" if "PNG" in flt else ".svg"
            self.export_plot(path)

    def export_plot(self, path: str | Path) -> bool:
        """The channel plots as shown (span and channels) as a figure: SVG, PDF or PNG."""
        path = Path(path)
        try:
            export_figure(self.doc, path, list(self.plots.plots), self.plots.visible_span())
        except UserError as exc:
            self.messages.error("Cannot export the plot", str(exc))
            return False
        except (OSError, ValueError) as exc:
            self.messages.error("Cannot export the plot", f"{path}: {exc}")
            return False
        self.messages.status(f"plot written to {path}")
        return True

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

    def fill_recent(self, menu: QtWidgets.QMenu) -> None:
        menu.clear()
        files = self.recent_files()
        for f in files:
            a = menu.addAction(f)
            a.triggered.connect(lambda _c=False, f=f: self.open_session(f))
        if not files:
            menu.addAction("(none)").setEnabled(False)

    # ---- autosave
    def autosave(self) -> Path | None:
        """Write the session beside itself (or to the user's data folder) if it changed.

        Never in a non-interactive window: it must leave the user's autosaves alone."""
        if not self.interactive or not self.is_modified() \
                or self.doc.undo_stack.index() == self._autosaved_index:
            return None
        target = autosave_path(self.doc.path)
        try:
            write_json_atomic(target, self.doc.session.to_json())
        except Exception as exc:  # autosave problems are reported once in the status bar
            self.messages.status(f"autosave failed: {exc}", 10000)
            return None
        self._autosaved_index = self.doc.undo_stack.index()
        return target

    def _remove_autosave(self, session_path: Path | None) -> None:
        if not self.interactive:
            return
        try:
            autosave_path(session_path).unlink(missing_ok=True)
        except OSError:
            pass

    def close(self) -> None:
        """The window closes (its changes saved or discarded); a load running stops."""
        self.autosave_timer.stop()
        self.corpus.loads.cancel()
        if not self.is_modified():
            self._remove_autosave(self.doc.path)
