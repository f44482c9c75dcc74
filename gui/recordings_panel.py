"""The Recordings panel: the session's recordings (the selected one, the overlays) and the
phone at which overlays are aligned."""

from __future__ import annotations

from PySide6 import QtCore, QtGui, QtWidgets

from .commands import RemoveRecording
from .curves import segments_of
from .document import Document


class RecordingsPanel(QtWidgets.QWidget):
    """Select a recording to tune on; tick others to overlay them."""

    #: the user asked to add recording files (the window's files open the dialog)
    addRequested = QtCore.Signal()

    def __init__(self, doc: Document, parent: QtWidgets.QWidget | None = None) -> None:
        super().__init__(parent)
        self.doc = doc
        self._warning_icon: QtGui.QIcon = self.style().standardIcon(
            QtWidgets.QStyle.StandardPixmap.SP_MessageBoxWarning)
        self.rec_list = QtWidgets.QListWidget()
        self.rec_list.setObjectName("recordings_list")
        self.rec_list.setToolTip("Recordings of the session. Select one to tune on it; tick "
                                 "others to overlay them (aligned at the phone chosen below).")
        self.rec_list.currentRowChanged.connect(self._on_row)
        self.rec_list.itemChanged.connect(self._on_item)
        self.align = QtWidgets.QComboBox()
        self.align.setObjectName("align_combo")
        self.align.setToolTip("overlaid recordings are shifted in time so that this phone "
                              "starts at the same instant as in the selected recording")
        self.align.currentIndexChanged.connect(self._on_align)
        add = QtWidgets.QPushButton("Add\u2026")
        add.setToolTip("add recordings to the session (or drop files on the window)")
        add.clicked.connect(self.addRequested)
        remove = QtWidgets.QPushButton("Remove")
        remove.setToolTip("remove the selected recording from the session")
        remove.clicked.connect(self.remove_current)
        lay = QtWidgets.QVBoxLayout(self)
        lay.setContentsMargins(4, 4, 4, 4)
        lay.addWidget(self.rec_list, 1)
        row = QtWidgets.QHBoxLayout()
        row.addWidget(add)
        row.addWidget(remove)
        lay.addLayout(row)
        lay.addWidget(QtWidgets.QLabel("Align overlays at phone:"))
        lay.addWidget(self.align)
        doc.recordingsChanged.connect(self.refresh)
        self.refresh()

    def refresh(self) -> None:
        d = self.doc
        with QtCore.QSignalBlocker(self.rec_list):
            self.rec_list.clear()
            for k, rec in enumerate(d.recordings):
                item = QtWidgets.QListWidgetItem(rec.path.name)
                tip = (f"{rec.path}\n{rec.format}, {rec.rate:g} Hz, {rec.duration:.2f} s, "
                       f"{len(segments_of(rec))} phones; channels {', '.join(rec.channels)}")
                if rec.warnings:
                    item.setIcon(self._warning_icon)
                    tip += "\n\nWhen it was loaded:\n" + "\n".join(
                        f"\u2022 {w}" for w in rec.warnings)
                item.setToolTip(tip)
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

    def _on_row(self, row: int) -> None:
        if row >= 0:
            self.doc.set_current(row)

    def _on_item(self, item: QtWidgets.QListWidgetItem) -> None:
        row = self.rec_list.row(item)
        self.doc.set_overlay(row, item.checkState() == QtCore.Qt.CheckState.Checked)

    def _on_align(self, index: int) -> None:
        self.doc.set_align_phone(self.align.itemData(index))

    def remove_current(self) -> None:
        if self.doc.recording is not None:
            self.doc.undo_stack.push(RemoveRecording(self.doc, self.doc.current))

    def step(self, step: int) -> None:
        """Select the next (``step`` = 1) or previous (-1) recording, round the list."""
        n = len(self.doc.recordings)
        if n:
            self.doc.set_current((self.doc.current + step) % n)
