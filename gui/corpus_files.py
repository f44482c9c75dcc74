"""Corpora into the window: *Add Folder…*, *Open EMU Database…*, sessions of many
recordings opened in the background, and *Relink…* when the data has moved.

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
from core.errors import Progress, UserError, shown, stop_if_asked
from core.preset import Preset
from core.recording import Recording
from core.recording_refs import FIT, RecordingRef
from core.relink import missing, relinked
from core.session import Session
from core.speakers import with_speaker_rest

from .commands import AddRecordings, RelinkRecordings, ReplacePreset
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
        self.loads = LoadProgress(files.window, files.doc, background=files.interactive)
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

    def add_folder(self, folder: str | Path, role: str = FIT,
                   pattern: re.Pattern[str] | None = None) -> bool:
        """Add every recording under ``folder`` (a folder or an EMU database) with ``role``
        and the speaker from ``pattern`` or the EMU session, read in the background; False
        when another load runs (nothing starts)."""
        folder = Path(folder)
        if self.loads.running():
            self.messages.status("recordings are being loaded: wait, or Cancel it", 8000)
            return False
        start = self.files.default_start()
        snapshot = self._snapshot(start[0] if start is not None else None)
        existing = self.doc.pairs

        def job(progress: Progress) -> tuple[Pairs, list[str], int]:
            found = expand(folder, role, progress=progress)
            pairs, problems = open_sources(snapshot, found.sources, pattern, progress)
            return shared_rest(existing, pairs), found.problems + problems, found.skipped

        started = self.loads.start(f"adding recordings from {folder.name}", job,
                                   lambda out: self._add(folder, start, *out), self._failed)
        self._adding = self.loads.running()  # not when it ran at once
        return started

    def _snapshot(self, preset: Preset | None = None) -> Session:
        """What a worker reads of the session: a copy (``preset``: in place of its own), so
        that edits meanwhile cannot change under it."""
        own = self.doc.preset if preset is None else preset
        return dataclasses.replace(self.doc.session, preset=own.copy(),
                                   recordings=list(self.doc.session.recordings))

    def _failed(self, text: str) -> None:
        self._adding = False
        self.messages.error("Cannot load the recordings", text)

    def _add(self, folder: Path, start: tuple[Preset | None, str] | None, pairs: Pairs,
             problems: list[str], skipped: int) -> None:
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
        Cancel). False when the session is small or the window does not interact (the
        caller reads it at once)."""
        if len(session.recordings) < BACKGROUND_FROM or not self.loads.background:
            return False

        stack = self.doc.undo_stack
        at = stack.index()

        def done(out: tuple[Pairs, list[str]]) -> None:
            if stack.index() != at and not self.files.confirm_discard():  # edited meanwhile
                self.messages.status(f"{path.name} not opened: the session being edited "
                                     "stays", 10000)
                return
            self.doc.adopt(session, *out, as_path=path if recovered else None)
            self.files.opened(path)

        return self.loads.start(f"opening {path.name}",
                                lambda progress: session.load_all(progress=progress), done,
                                lambda text: self.messages.error("Cannot open the session",
                                                                 f"{shown(path)}: {text}"))

    # -- Relink ----------------------------------------------------------------------------
    def relink_dialog(self) -> None:
        """*File → Relink…*: the folder to find the missing recordings under."""
        lost = missing(self.doc.session)
        if not lost:
            self.messages.status("every recording of the session is where it expects it: "
                                 "nothing to relink", 8000)
            return
        folder = QtWidgets.QFileDialog.getExistingDirectory(
            self.files.window, f"Relink: the folder to find {len(lost)} missing "
            "recording(s) under", str(self.doc.session.folder))
        if folder:
            self.relink(folder)

    def relink(self, folder: str | Path) -> bool:
        """Find the missing recordings under ``folder`` (by file name, checked by checksum)
        and load them, in the background; their new paths are one undo step, and what is
        not found is named. False when nothing is missing or another load runs."""
        folder = Path(folder)
        if self.loads.running():
            self.messages.status("recordings are being loaded: wait, or Cancel it", 8000)
            return False
        snapshot, existing = self._snapshot(), self.doc.pairs
        if not missing(snapshot):
            return False

        def job(progress: Progress) -> tuple[Pairs, list[str]]:
            refs, problems = relinked(snapshot, folder, progress)
            pairs = []
            for k, ref in enumerate(refs):
                stop_if_asked(progress, k, len(refs))
                try:
                    pairs.append((ref, snapshot.load_recording(ref)))
                except UserError as exc:
                    problems.append(str(exc))
            return shared_rest(existing, pairs), problems

        return self.loads.start(f"relinking under {folder.name}", job,
                                lambda out: self._relinked(folder, *out), self._failed)

    def _relinked(self, folder: Path, pairs: Pairs, problems: list[str]) -> None:
        if pairs:
            self.doc.undo_stack.push(RelinkRecordings(
                self.doc, pairs, f"relink {len(pairs)} recording(s) under {folder.name}"))
            self.messages.status(f"found {len(pairs)} recording(s) again under "
                                 f"{shown(folder)}", 15000)
        if problems:
            self.show_problems("Some recordings were not found again" if pairs
                               else "No recording found again", problems)


def shared_rest(existing: Pairs, pairs: Pairs) -> Pairs:
    """``pairs`` with the rest of their speakers, shared with the ``existing`` recordings of
    each (:func:`core.speakers.with_speaker_rest`), as when the session is opened again."""
    return with_speaker_rest(existing + pairs)[len(existing):]
