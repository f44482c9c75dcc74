"""The parameter table: every model phoneme by every parameter on the selected channel.

Editable (each edit one undo step; a paste one step), sortable by any column, cells outside
their bounds red and on a bound amber; Ctrl+C copies the selected cells and Ctrl+V pastes
as tab-separated text, as spreadsheets exchange them.
"""

from __future__ import annotations

from PySide6 import QtCore, QtGui, QtWidgets

from core.bounds import outside_text
from core.preset import check_value

from .commands import SetParam
from .document import Document
from .param_panel import PANEL_PARAMS

OUTSIDE = QtGui.QColor(255, 200, 200)
AT_BOUND = QtGui.QColor(255, 236, 179)
_ROLE_PHONEME = QtCore.Qt.ItemDataRole.UserRole


class ParamTable(QtWidgets.QTableWidget):
    """Phonemes x parameters of the selected channel."""

    def __init__(self, doc: Document, parent: QtWidgets.QWidget | None = None) -> None:
        super().__init__(0, len(PANEL_PARAMS), parent)
        self.doc = doc
        self.setObjectName("param_table")
        self.setHorizontalHeaderLabels(list(PANEL_PARAMS))
        self.setSortingEnabled(True)
        self.verticalHeader().setVisible(False)
        self.setToolTip("parameters of every phoneme on the selected channel: double-click to "
                        "edit; red = outside its bounds, amber = a free value on a bound; "
                        "Ctrl+C / Ctrl+V copy and paste tab-separated cells (a spreadsheet's)")
        self._filling = False
        self._cells: dict[tuple[str, str], QtWidgets.QTableWidgetItem] = {}
        self.itemChanged.connect(self._on_item)
        self.itemDoubleClicked.connect(self._select_row)
        doc.changed.connect(self._on_changed)
        doc.boundChanged.connect(lambda *_: self.refresh())
        doc.on_view_change(self.refresh)
        self.refresh()

    def refresh(self) -> None:
        doc = self.doc
        self._filling = True
        order = self.horizontalHeader().sortIndicatorSection()
        self.setSortingEnabled(False)
        try:
            phon = doc.phonemes()
            cells: dict[tuple[str, str], QtWidgets.QTableWidgetItem] = {}
            self._cells = cells
            self.setRowCount(len(phon))
            self.setColumnCount(len(PANEL_PARAMS) + 1)
            self.setHorizontalHeaderLabels(["phoneme", *PANEL_PARAMS])
            flags = QtCore.Qt.ItemFlag.ItemIsSelectable | QtCore.Qt.ItemFlag.ItemIsEnabled
            for r, ph in enumerate(phon):
                head = QtWidgets.QTableWidgetItem(ph)
                head.setFlags(flags)
                head.setData(_ROLE_PHONEME, ph)
                self.setItem(r, 0, head)
                for c, name in enumerate(PANEL_PARAMS, start=1):
                    v = doc.value(ph, doc.channel, name)
                    item = QtWidgets.QTableWidgetItem()
                    item.setData(QtCore.Qt.ItemDataRole.EditRole, float(v))
                    item.setData(_ROLE_PHONEME, ph)
                    item.setFlags(flags if doc.locked
                                  else flags | QtCore.Qt.ItemFlag.ItemIsEditable)
                    self._mark(item, ph, name, v)
                    self.setItem(r, c, item)
                    cells[(ph, name)] = item
        finally:
            self.setSortingEnabled(True)
            self.sortByColumn(order, self.horizontalHeader().sortIndicatorOrder())
            self._filling = False

    def _on_changed(self, phoneme: str, channel: str) -> None:
        """One phoneme changed (a slider step): only its cells, without re-sorting."""
        if channel not in ("", self.doc.channel):
            return
        if phoneme == "" or self.cell_of(phoneme, PANEL_PARAMS[0]) is None:
            self.refresh()
            return
        self._filling = True
        try:
            for name in PANEL_PARAMS:
                item = self.cell_of(phoneme, name)
                v = self.doc.value(phoneme, self.doc.channel, name)
                if item is None:
                    continue
                if item.data(QtCore.Qt.ItemDataRole.EditRole) != v:
                    item.setData(QtCore.Qt.ItemDataRole.EditRole, float(v))
                # typed into the cell or not, its marking follows the new value
                self._mark(item, phoneme, name, v)
        finally:
            self._filling = False

    def _mark(self, item: QtWidgets.QTableWidgetItem, ph: str, name: str, v: float) -> None:
        """Colour and explain a cell outside its bounds, or free on one; only what changed
        is set (a slider step passes here for every cell of its phoneme)."""
        brush, tip = QtGui.QBrush(), ""
        try:
            b = self.doc.bound(ph, self.doc.channel, name)
        except Exception:  # no session bounds for this phoneme
            b = None
        if b is not None:
            why = outside_text(name, v, b.lower, b.upper)
            if why:
                brush, tip = OUTSIDE, why
            elif b.free and v in (b.lower, b.upper):  # a fixed value on a bound is by design
                brush = AT_BOUND
                tip = f"{name} is on its {'lower' if v == b.lower else 'upper'} bound"
        if item.background() != brush:
            item.setBackground(brush)
        if item.toolTip() != tip:
            item.setToolTip(tip)

    def cell_of(self, phoneme: str, name: str) -> QtWidgets.QTableWidgetItem | None:
        """The cell of one phoneme's parameter (sorting moves the items, it keeps them)."""
        return self._cells.get((phoneme, name))

    # -- edits ------------------------------------------------------------------------------
    def _on_item(self, item: QtWidgets.QTableWidgetItem) -> None:
        if self._filling or item.column() == 0:
            return
        ph = item.data(_ROLE_PHONEME)
        name = PANEL_PARAMS[item.column() - 1]
        self.set_values([(ph, name, item.data(QtCore.Qt.ItemDataRole.EditRole))])

    def set_values(self, changes: list[tuple[str, str, object]]) -> int:
        """Set (phoneme, parameter, value) cells as one undo step; returns how many changed
        (a value that is not a number, or not allowed, is left as it was)."""
        doc = self.doc
        if doc.locked:
            self.refresh()
            return 0
        todo = []
        for ph, name, raw in changes:
            try:
                v = float(raw)
                check_value(name, v)
            except (TypeError, ValueError):
                continue
            old = doc.value(ph, doc.channel, name)
            if v != old:
                todo.append(SetParam(doc, ph, doc.channel, name, old, v))
        if len(todo) > 1:
            doc.undo_stack.beginMacro(f"paste {len(todo)} values on {doc.channel}")
        for cmd in todo:
            doc.undo_stack.push(cmd)
        if len(todo) > 1:
            doc.undo_stack.endMacro()
        if not todo:
            self.refresh()
        return len(todo)

    def _select_row(self, item: QtWidgets.QTableWidgetItem) -> None:
        if item.column() == 0:
            self.doc.select(phoneme=item.data(_ROLE_PHONEME))

    # -- clipboard --------------------------------------------------------------------------
    def copy_text(self) -> str:
        """The selected cells as tab-separated lines (the rectangle around them)."""
        idx = self.selectedIndexes()
        if not idx:
            return ""
        rows = sorted({i.row() for i in idx})
        cols = sorted({i.column() for i in idx})
        lines = []
        for r in rows:
            cells = []
            for c in cols:
                it = self.item(r, c)
                v = "" if it is None else it.data(QtCore.Qt.ItemDataRole.EditRole)
                cells.append(f"{v:.10g}" if isinstance(v, float) else str(v))
            lines.append("\t".join(cells))
        return "\n".join(lines)

    def paste_text(self, text: str) -> int:
        """Tab-separated values into the cells from the current one down and right."""
        r0, c0 = max(self.currentRow(), 0), max(self.currentColumn(), 1)
        changes = []
        for dr, line in enumerate(text.rstrip("\n").splitlines()):
            for dc, cell in enumerate(line.split("\t")):
                r, c = r0 + dr, c0 + dc
                if r < self.rowCount() and 1 <= c <= len(PANEL_PARAMS) and cell.strip():
                    ph = self.item(r, 0).data(_ROLE_PHONEME)
                    changes.append((ph, PANEL_PARAMS[c - 1], cell.strip()))
        return self.set_values(changes)

    def keyPressEvent(self, ev: QtGui.QKeyEvent) -> None:  # noqa: N802 (Qt API)
        if ev.matches(QtGui.QKeySequence.StandardKey.Copy):
            QtWidgets.QApplication.clipboard().setText(self.copy_text())
            return
        if ev.matches(QtGui.QKeySequence.StandardKey.Paste):
            self.paste_text(QtWidgets.QApplication.clipboard().text())
            return
        super().keyPressEvent(ev)
