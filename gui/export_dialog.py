"""*File -> Export animation...*: the current recording's phones (real or synthesised) under
the session's preset, as a trajectories CSV, an MPEG-4 FAP file or a Live Link Face CSV
(:func:`core.animation.export`, written atomically; what ``coartic synth`` writes for the same
phones and settings). The warnings (channels a format cannot express, symbols the preset does
not know) are shown in a dialog, never dropped.
"""

from __future__ import annotations

from pathlib import Path

from PySide6 import QtWidgets

from core import animation
from core.errors import UserError
from core.metrics import recording_rate
from core.recording import Recording

from .document import Document
from .messages import Messages
from .synth_dialog import add_footer, unknown_symbols
from .user_settings import settings

#: the file suffix and dialog filter of each format
SUFFIXES = {"csv": ".csv", "fap": ".fap", "livelink": ".csv"}
FILTERS = {"csv": "Trajectories CSV (*.csv)", "fap": "MPEG-4 FAP file (*.fap)",
           "livelink": "Live Link Face CSV (*.csv)"}
MAPPING_FILTER = "Mapping files (*.json);;All files (*)"
#: the user's settings key of the last file written (an absolute path)
LAST_FILE_KEY = "export_animation/file"


class ExportDialog(QtWidgets.QDialog):
    """The export settings and the file; OK writes it (:attr:`warnings` then holds what the
    export said)."""

    def __init__(self, doc: Document, parent: QtWidgets.QWidget | None = None) -> None:
        super().__init__(parent)
        self.setWindowTitle("Export animation")
        self.doc = doc
        self.warnings: list[str] = []
        self.written: Path | None = None
        form = QtWidgets.QFormLayout(self)
        rec = doc.recording
        form.addRow("Recording", QtWidgets.QLabel(rec.path.name if rec is not None else "none"))
        self.format = QtWidgets.QComboBox()
        for fmt, text in (("csv", "CSV (mm)"), ("fap", "MPEG-4 FAP file"),
                          ("livelink", "Live Link Face CSV (ARKit)")):
            self.format.addItem(text, fmt)
        form.addRow("Format", self.format)
        self.fps = self._spin(1.0, 1000.0, 100.0, " fps")
        form.addRow("Frame rate", self.fps)
        self.mns0 = self._spin(1.0, 500.0, animation.DEFAULT_MNS0_MM, " mm")
        self.mns0.setToolTip("FAP: the head's mouth-nose separation (MNS0)")
        self.mw0 = self._spin(1.0, 500.0, animation.DEFAULT_MW0_MM, " mm")
        self.mw0.setToolTip("FAP: the head's mouth width (MW0)")
        form.addRow("MNS0", self.mns0)
        form.addRow("MW0", self.mw0)
        self.absolute = QtWidgets.QCheckBox("absolute positions (add the recording's rest "
                                            "values)")
        form.addRow("CSV", self.absolute)
        self.mapping = QtWidgets.QLineEdit()
        self.mapping.setPlaceholderText("the shipped mapping")
        self.mapping.setToolTip("FAP / Live Link: a mapping file replacing the shipped one")
        form.addRow("Mapping", self._with_browse(self.mapping, self._browse_mapping))
        self.out = QtWidgets.QLineEdit(str(settings().value(LAST_FILE_KEY, "") or ""))
        form.addRow("File", self._with_browse(self.out, self._browse_out))
        self.message, self.buttons = add_footer(self, form)
        self.format.currentIndexChanged.connect(self._on_format)
        self._on_format()
        self.resize(560, self.sizeHint().height())

    @staticmethod
    def _spin(lo: float, hi: float, value: float, suffix: str) -> QtWidgets.QDoubleSpinBox:
        s = QtWidgets.QDoubleSpinBox()
        s.setRange(lo, hi)
        s.setDecimals(1)
        s.setValue(value)
        s.setSuffix(suffix)
        return s

    @staticmethod
    def _with_browse(edit: QtWidgets.QLineEdit, slot: object) -> QtWidgets.QWidget:
        w = QtWidgets.QWidget()
        row = QtWidgets.QHBoxLayout(w)
        row.setContentsMargins(0, 0, 0, 0)
        row.addWidget(edit, 1)
        b = QtWidgets.QPushButton("Browse\u2026")
        b.clicked.connect(slot)
        row.addWidget(b)
        return w

    def fmt(self) -> str:
        return str(self.format.currentData())

    def _on_format(self) -> None:
        fmt = self.fmt()
        self.mns0.setEnabled(fmt == "fap")
        self.mw0.setEnabled(fmt == "fap")
        self.absolute.setEnabled(fmt == "csv")
        self.mapping.setEnabled(fmt != "csv")
        self.out.setText(str(self._file_for(fmt)))

    def _file_for(self, fmt: str) -> Path:
        """The file shown for ``fmt``: the one in the field (else the last one written, else
        the recording's name beside the session) with the format's suffix, as an absolute
        path."""
        rec = self.doc.recording
        text = self.out.text().strip()
        if text:
            path = Path(text).expanduser()
        else:
            folder = self.doc.path.parent if self.doc.path else Path.cwd()
            path = folder / (rec.path.stem if rec is not None else "animation")
        path = path.absolute()
        return (path if path.name else path / "animation").with_suffix(SUFFIXES[fmt])

    def _browse_mapping(self) -> None:
        path, _ = QtWidgets.QFileDialog.getOpenFileName(self, "Mapping file", "",
                                                        MAPPING_FILTER)
        if path:
            self.mapping.setText(path)

    def _browse_out(self) -> None:
        fmt = self.fmt()
        path, _ = QtWidgets.QFileDialog.getSaveFileName(self, "Export animation",
                                                        self.out.text(), FILTERS[fmt])
        if path:
            self.out.setText(path if Path(path).suffix else path + SUFFIXES[fmt])

    def export(self) -> list[str]:
        """Write the file; returns the warnings. UserError/OSError when it cannot."""
        rec: Recording | None = self.doc.recording
        if rec is None or not rec.phones:
            raise UserError("the current recording has no phones to animate")
        out = self.out.text().strip()
        if not out:
            raise UserError("choose the file to write")
        fmt = self.fmt()
        options = animation.ExportSettings(self.mns0.value(), self.mw0.value(),
                                           self.mapping.text().strip() or None)
        rest = dict(rec.rest) if fmt == "csv" and self.absolute.isChecked() else None
        warnings = animation.export(out, self.doc.preset, rec.phones, fmt, self.fps.value(),
                                    settings=options, rest=rest,
                                    speech_rate=recording_rate(rec, self.doc.preset))
        unknown = unknown_symbols(self.doc.preset, [s.label for s in rec.phones])
        if unknown:
            warnings = [f"the preset has no entry or class for {', '.join(unknown)}; their "
                        "segments use the default parameters", *warnings]
        self.written = Path(out).expanduser().absolute()
        settings().setValue(LAST_FILE_KEY, str(self.written))
        return warnings

    def accept(self) -> None:
        try:
            self.warnings = self.export()
        except (UserError, OSError) as exc:
            self.message.setStyleSheet("color: #b00")
            self.message.setText(str(exc))
            return
        super().accept()


def open_export_dialog(parent: QtWidgets.QWidget, doc: Document,
                       messages: Messages) -> ExportDialog:
    """Show the dialog (window-modal, not blocking); after OK the warnings are shown."""
    dialog = ExportDialog(doc, parent)

    def done() -> None:
        what = f"animation written to {dialog.written}"
        messages.status(what, 10000)
        if dialog.warnings:
            messages.info("Exported with warnings", f"<p>{what}</p><ul>" + "".join(
                f"<li>{w}</li>" for w in dialog.warnings) + "</ul>")

    dialog.accepted.connect(done)
    dialog.open()
    return dialog
