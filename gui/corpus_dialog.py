"""The dialog of *Add Folder…* and *Open EMU Database…*: the folder, the recordings' role
and a speaker pattern (optional). It checks what it can before it closes (the folder exists,
is an EMU database where one is asked for, the pattern is a regular expression) and says
what is wrong under its fields; it never blocks the window."""

from __future__ import annotations

import re
from pathlib import Path

from PySide6 import QtCore, QtWidgets

from core.corpus import compile_pattern, is_emu_database
from core.errors import UserError, shown
from core.recording_refs import ROLES

#: the HPRC file names' speaker (``F01_B01_S01_R01_N.mat``: F01), shown as an example
EXAMPLE_PATTERN = r"^([FM]\d+)_"


class CorpusDialog(QtWidgets.QDialog):
    """Choose a folder (``emu``: an EMU database folder), a role and a speaker pattern;
    :attr:`chosen` ``(folder, role, pattern or None)`` when the user confirms."""

    chosen = QtCore.Signal(object, str, object)

    def __init__(self, parent: QtWidgets.QWidget, *, emu: bool, start: str = "") -> None:
        super().__init__(parent)
        self.emu = emu
        self.setWindowTitle("Open EMU Database" if emu else "Add Folder")
        self.folder = QtWidgets.QLineEdit(start)
        self.folder.setPlaceholderText("the EMU database folder (with its *_DBconfig.json)"
                                       if emu else "a folder of recordings (searched at any "
                                       "depth)")
        browse = QtWidgets.QPushButton("Browse\u2026")
        browse.clicked.connect(self._browse)
        self.role = QtWidgets.QComboBox()
        self.role.addItems(list(ROLES))
        self.role.setToolTip("fit: the refinement fits them; validate: they only judge the fit")
        self.pattern = QtWidgets.QLineEdit()
        self.pattern.setPlaceholderText(f"e.g. {EXAMPLE_PATTERN} (empty: "
                                        + ("the EMU session" if emu else "none") + ")")
        self.pattern.setToolTip(
            "a regular expression searched in each file name: its first group (else the "
            "whole match) is the recording's speaker"
            + ("; without one, or where it does not match, the EMU session is the speaker"
               if emu else ""))
        self.problem = QtWidgets.QLabel()
        self.problem.setWordWrap(True)
        self.problem.setStyleSheet("color: #b00020")
        self.problem.hide()
        row = QtWidgets.QHBoxLayout()
        row.addWidget(self.folder, 1)
        row.addWidget(browse)
        form = QtWidgets.QFormLayout()
        form.addRow("Database:" if emu else "Folder:", row)
        form.addRow("Role:", self.role)
        form.addRow("Speaker pattern:", self.pattern)
        self.buttons = QtWidgets.QDialogButtonBox(
            QtWidgets.QDialogButtonBox.StandardButton.Ok
            | QtWidgets.QDialogButtonBox.StandardButton.Cancel)
        self.buttons.button(QtWidgets.QDialogButtonBox.StandardButton.Ok).setText(
            "Open" if emu else "Add")
        self.buttons.accepted.connect(self._confirm)
        self.buttons.rejected.connect(self.reject)
        lay = QtWidgets.QVBoxLayout(self)
        lay.addLayout(form)
        lay.addWidget(self.problem)
        lay.addWidget(self.buttons)
        self.resize(560, self.sizeHint().height())

    def _browse(self) -> None:
        path = QtWidgets.QFileDialog.getExistingDirectory(
            self, self.windowTitle(), self.folder.text())
        if path:
            self.folder.setText(path)

    def _say(self, text: str) -> None:
        self.problem.setText(text)
        self.problem.show()

    def _confirm(self) -> None:
        text = self.folder.text().strip()
        folder = Path(text).expanduser()
        if not text or not folder.is_dir():
            self._say(f"{shown(folder)}: not a folder" if text else "choose a folder")
            return
        if self.emu and not is_emu_database(folder):
            self._say(f"{shown(folder)}: not an EMU database (no *_DBconfig.json in it); "
                      "File \u2192 Add Folder\u2026 takes any folder of recordings")
            return
        pattern: re.Pattern[str] | None = None
        if self.pattern.text().strip():
            try:
                pattern = compile_pattern(self.pattern.text().strip())
            except UserError as exc:
                self._say(str(exc))
                return
        self.accept()
        self.chosen.emit(folder, self.role.currentText(), pattern)
