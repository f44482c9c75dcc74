"""Corpora into the window: *Add Folder…*, *Open EMU Database…*, and sessions of many
recordings opened in the background.

The recordings are found and read as ``coartic session new`` does (:mod:`core.corpus`), in
a worker thread with a progress bar and Cancel (:mod:`gui.load_progress`). What was read is
added as one undo step; Cancel adds nothing. The problems (no recordings, broken bundles,
files already in the session, a pattern that misses file names) go to one dialog naming
them, and what could be read is added.
"""

from __future__ import annotations

import dataclasses
import re
from pathlib import Path
from typing import TYPE_CHECKING

from PySide6 import QtCore, QtWidgets

from core.corpus import expand, open_sources
from core.errors import Progress, shown
from core.recording import Recording
from core.recording_refs import RecordingRef
from core.session import Session
from core.speakers import with_speaker_rest

from .commands import AddRecordings, ReplacePreset
from .corpus_dialog import CorpusDialog
from .load_progress import LoadProgress

if TYPE_CHECKING:
    from .files import Files

#: a session of at least this many recordings opens in the background (fewer open at once)
BACKGROUND_FROM = 10
#: the problems a dialog lists in full (the rest in its details)
LISTED = 12

Pairs = list[tuple[RecordingRef, Recording]]


class CorpusFiles(QtCore.QObject):
    """The corpus commands of one window's :class:`gui.files.Files`."""

    def __init__(self, files: Files) -> None:
        super().__init__(files)
        self.files, self.doc, self.messages = files, files.doc, files.messages
        self.loads = LoadProgress(files.window, files.doc)
        self.dialog: CorpusDialog | None = None
        self._adding = False
        self.doc.aboutToReset.connect(self._on_reset)

    def _on_reset(self) -> None:
        if self._adding:  # another session replaces the one the recordings were for
            self.loads.cancel()

    # -- Add Folder, Open EMU Database -------------------------------------------------
    def add_folder_dialog(self, emu: bool = False) -> CorpusDialog:
        """The dialog of *Add Folder…* (``emu``: *Open EMU Database…*), open, not blocking."""
        start = str(self.doc.path.parent) if self.doc.path else ""
        self.dialog = CorpusDialog(self.files.window, emu=emu, start=start)
        self.dialog.chosen.connect(self.add_folder)
        self.dialog.open()
        return self.dialog

    def add_folder(self, folder: str | Path, role: str = "fit",
                   pattern: re.Pattern[str] | None = None) -> bool:
        """Add every recording under ``folder`` (a folder or an EMU database) with ``role``
        and the speaker from ``pattern`` or the EMU session, read in the background; False
        when another load runs (nothing starts)."""
        folder = Path(folder)
        if self.loads.running():
            self.messages.status("recordings are being loaded: wait, or Cancel it", 8000)
            return False
        start = self.files.default_start()
        preset = start[0] if start is not None and start[0] is not None else self.doc.preset
        # what the worker reads: a copy, so that edits meanwhile cannot change under it
        snapshot = dataclasses.replace(self.doc.session, preset=preset.copy(),
                                       recordings=list(self.doc.session.recordings))
        existing = self.doc.pairs

        def job(progress: Progress) -> tuple[Pairs, list[str], int]:
            found = expand(folder, role)
            pairs, problems = open_sources(snapshot, found.sources, pattern, progress)
            # a speaker's recordings share its rest, as when the session is opened again
            pairs = with_speaker_rest(existing + pairs)[len(existing):]
            return pairs, found.problems + problems, found.skipped

        self._adding = self.loads.start(
            f"adding recordings from {folder.name}", job,
            lambda out: self._add(folder, start, *out), self._failed)
        return self._adding

    def _failed(self, text: str) -> None:
        self._adding = False
        self.messages.error("Cannot load the recordings", text)

    def _add(self, folder: Path, start: tuple | None, pairs: Pairs, problems: list[str],
             skipped: int) -> None:
        self._adding = False
        stack = self.doc.undo_stack
        if pairs:
            first = len(self.doc.pairs)
            text = f"add {len(pairs)} recording(s) from {folder.name}"
            stack.beginMacro(text)
            if start is not None and start[0] is not None:
                stack.push(ReplacePreset(self.doc, start[0], "start from the default preset"))
            stack.push(AddRecordings(self.doc, pairs, text))
            stack.endMacro()
            self.doc.set_current(first)
            self.messages.status(
                f"added {len(pairs)} recording(s) from {shown(folder)}"
                + (f"; {skipped} file(s) that are no recording skipped" if skipped else "")
                + (f"; {start[1]}" if start is not None else ""), 15000)
        if problems:
            self.show_problems("Some recordings were not added" if pairs
                               else "No recordings added", problems)

    def show_problems(self, title: str, problems: list[str]) -> QtWidgets.QMessageBox:
        """One dialog naming every problem (the first :data:`LISTED`, all in its details)."""
        more = len(problems) - LISTED
        box = self.messages.error(title, "\n".join(problems[:LISTED]) + (
            f"\n\u2026 and {more} more (Show Details)" if more > 0 else ""))
        if more > 0:
            box.setDetailedText("\n".join(problems))
        return box

    # -- sessions of many recordings -------------------------------------------------------
    def open_in_background(self, session: Session, path: Path, recovered: bool) -> bool:
        """Read the recordings of a session of :data:`BACKGROUND_FROM` or more in the
        background, then edit it (the one being edited stays until then, and after a
        Cancel). False when the session is small or the window not interactive (the caller
        reads it at once)."""
        if len(session.recordings) < BACKGROUND_FROM or not self.files.interactive:
            return False

        def done(out: tuple[Pairs, list[str]]) -> None:
            self.doc.adopt(session, *out, as_path=path if recovered else None)
            self.files.opened(path)

        return self.loads.start(f"opening {path.name}",
                                lambda progress: session.load_all(progress=progress), done,
                                lambda text: self.messages.error("Cannot open the session",
                                                                 f"{shown(path)}: {text}"))
