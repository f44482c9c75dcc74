"""*File -> Synthesise from phones...*: a phone sequence (a .pho, TextGrid or .lab file, or a
typed ``_:200 b:80 a:120`` string) at a rate scale, added to the session as a recording
without data (its model curves, phone labels and targets, tunable like any other), one undo
step. Symbols the preset cannot place are named once each, in the dialog and the status line.
"""

from __future__ import annotations

from collections.abc import Callable
from dataclasses import dataclass
from pathlib import Path

from PySide6 import QtWidgets

from core.errors import UserError
from core.labels import REST
from core.preset import Preset
from core.recording import Segment
from core.timings import phones_from_string, read_phones, scale_rate

from .commands import AddRecording
from .document import Document
from .messages import Messages

TIMINGS_FILTER = "Phone timings (*.pho *.TextGrid *.lab);;All files (*)"


def unknown_symbols(preset: Preset, labels: list[str]) -> list[str]:
    """The model phonemes of ``labels`` the preset has no entry or class for (each once)."""
    return [m for m in preset.missing(labels) if m != REST]


def add_footer(dialog: QtWidgets.QDialog, form: QtWidgets.QFormLayout
               ) -> tuple[QtWidgets.QLabel, QtWidgets.QDialogButtonBox]:
    """A dialog's last rows: a wrapping message line (what is wrong with the input) and
    OK / Cancel wired to accept and reject."""
    message = QtWidgets.QLabel()
    message.setWordWrap(True)
    form.addRow(message)
    buttons = QtWidgets.QDialogButtonBox(QtWidgets.QDialogButtonBox.StandardButton.Ok
                                         | QtWidgets.QDialogButtonBox.StandardButton.Cancel)
    buttons.accepted.connect(dialog.accept)
    buttons.rejected.connect(dialog.reject)
    form.addRow(buttons)
    return message, buttons


@dataclass
class Phones:
    """What the dialog read: the phones (rate scale applied), a name, the notes to show."""

    phones: list[Segment]
    name: str
    warnings: list[str]
    unknown: list[str]


class SynthDialog(QtWidgets.QDialog):
    """Choose the phones; :attr:`result_phones` holds them once accepted."""

    def __init__(self, preset: Preset, parent: QtWidgets.QWidget | None = None) -> None:
        super().__init__(parent)
        self.setWindowTitle("Synthesise from phones")
        self.preset = preset
        self.result_phones: Phones | None = None
        form = QtWidgets.QFormLayout(self)
        self.typed_choice = QtWidgets.QRadioButton("Typed phones")
        self.file_choice = QtWidgets.QRadioButton("Timings file")
        self.typed_choice.setChecked(True)
        self.typed = QtWidgets.QLineEdit()
        self.typed.setPlaceholderText("_:200 b:80 a:120 _:200   (name:duration in ms)")
        self.typed.textEdited.connect(lambda _t: self.typed_choice.setChecked(True))
        self.file = QtWidgets.QLineEdit()
        self.file.setPlaceholderText("an MBROLA .pho, a Praat TextGrid or a .lab file")
        self.file.textEdited.connect(lambda _t: self.file_choice.setChecked(True))
        browse = QtWidgets.QPushButton("Browse\u2026")
        browse.clicked.connect(self._browse)
        file_row = QtWidgets.QHBoxLayout()
        file_row.addWidget(self.file, 1)
        file_row.addWidget(browse)
        form.addRow(self.typed_choice, self.typed)
        form.addRow(self.file_choice, file_row)
        self.rate = QtWidgets.QDoubleSpinBox()
        self.rate.setRange(0.1, 10.0)
        self.rate.setSingleStep(0.1)
        self.rate.setDecimals(2)
        self.rate.setValue(1.0)
        self.rate.setToolTip("speak the phones this many times as fast (every duration divided "
                             "by it); the preset's speech-rate behaviour applies")
        form.addRow("Rate scale", self.rate)
        self.name = QtWidgets.QLineEdit()
        self.name.setPlaceholderText("default: the file's name, or 'typed phones'")
        form.addRow("Name", self.name)
        self.message, self.buttons = add_footer(self, form)
        self.resize(560, self.sizeHint().height())

    def _browse(self) -> None:
        path, _ = QtWidgets.QFileDialog.getOpenFileName(self, "Phone timings", "",
                                                        TIMINGS_FILTER)
        if path:
            self.file.setText(path)
            self.file_choice.setChecked(True)

    def read(self) -> Phones:
        """The phones as chosen; UserError/FormatError says what is wrong."""
        if self.file_choice.isChecked():
            text = self.file.text().strip()
            if not text:
                raise UserError("choose a timings file (.pho, TextGrid or .lab)")
            phones, warnings = read_phones(Path(text))
            name = Path(text).name
        else:
            phones, warnings = phones_from_string(self.typed.text())
            name = "typed phones"
        if self.rate.value() != 1.0:
            phones = scale_rate(phones, self.rate.value())
            name += f" \u00d7{self.rate.value():g}"
        name = self.name.text().strip() or name
        unknown = unknown_symbols(self.preset, [s.label for s in phones])
        return Phones(phones, name, list(warnings), unknown)

    def accept(self) -> None:
        try:
            self.result_phones = self.read()
        except UserError as exc:
            self.message.setStyleSheet("color: #b00")
            self.message.setText(str(exc))
            return
        self.message.setStyleSheet("")
        self.message.setText(describe(self.result_phones))
        super().accept()


def describe(result: Phones) -> str:
    """One line: how many phones, how long, and what the preset does not know."""
    end = result.phones[-1].end if result.phones else 0.0
    bits = [f"{result.name}: {len(result.phones)} phones, {end:.2f} s"]
    if result.unknown:
        bits.append(f"no entry or class for {', '.join(result.unknown)} (default parameters)")
    bits += result.warnings
    return "; ".join(bits)


def add_phones(doc: Document, messages: Messages, result: Phones, note: str = "") -> None:
    """Add the phones as a recording without data (one undo step) and select it; ``note``
    (where its values came from) follows the status line's description."""
    ref, rec = doc.session.open_phones(result.phones, result.name)
    doc.undo_stack.push(AddRecording(doc, ref, rec))
    doc.set_current(len(doc.recordings) - 1)
    messages.status(describe(result) + (f"; {note}" if note else ""), 15000)


def open_synth_dialog(parent: QtWidgets.QWidget, doc: Document, messages: Messages,
                      start: Callable[[], tuple[str, bool] | None] | None = None,
                      preset: Preset | None = None) -> SynthDialog:
    """Show the dialog (window-modal, not blocking); its OK adds the phones. ``preset`` is
    what they will be drawn with, if not the session's (the default preset an empty session
    starts from), and ``start`` gives the session that preset as its OK adds the phones
    (returning what it says and whether it pushed an undo step)."""
    dialog = SynthDialog(preset if preset is not None else doc.preset, parent)

    def accepted() -> None:
        if dialog.result_phones is not None:
            started = start() if start is not None else None
            add_phones(doc, messages, dialog.result_phones, started[0] if started else "")

    dialog.accepted.connect(accepted)
    dialog.open()
    return dialog
