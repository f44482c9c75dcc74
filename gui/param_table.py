"""The parameter table: every model phoneme by every parameter on the selected channel.

Its caption names the channel. Values are in the units the Parameters panel shows (dt in
ms), named in every header. Editable (each edit one undo step; a paste one step), sortable
by any column (it opens sorted by phoneme, A to Z), cells outside their bounds red and on a
bound amber. The phoneme column stays in place when the table scrolls sideways.

Ctrl+C copies the selected cells as tab-separated text, as spreadsheets exchange them, with
a header line (``phoneme``, ``T (mm)``, ``dt (ms)``, ...) and each row's phoneme first.
Ctrl+V pastes such text back by its headers and phonemes, or bare values from the current
cell down and right. A paste is all or nothing: a cell that is not a number, or outside
its bounds, refuses the paste, and :attr:`ParamTable.refused` says which cell and why.
"""

from __future__ import annotations

from PySide6 import QtCore, QtGui, QtWidgets

from core import units
from core.bounds import outside_text
from core.params import CHANNELS
from core.values import check_value

from .commands import SetParam
from .document import Document
from .param_panel import PANEL_PARAMS

OUTSIDE = QtGui.QColor(255, 200, 200)
AT_BOUND = QtGui.QColor(255, 236, 179)
_ROLE_PHONEME = QtCore.Qt.ItemDataRole.UserRole
_EDIT = QtCore.Qt.ItemDataRole.EditRole
PHONEME_HEADER = "phoneme"
#: at most this many refused cells are named in one message
_MAX_NAMED = 4


def _number(text: str) -> bool:
    try:
        float(text)
    except ValueError:
        return False
    return True


class _PhonemeItem(QtWidgets.QTableWidgetItem):
    """A phoneme's name: sorts A to Z whatever the case (``a`` beside ``A``)."""

    def __lt__(self, other: QtWidgets.QTableWidgetItem) -> bool:
        a, b = self.text(), other.text()
        return (a.casefold(), a) < (b.casefold(), b)


class _FrozenColumn(QtWidgets.QTableView):
    """The phoneme column drawn over the table's left edge: it scrolls up and down with the
    table, never sideways (Qt's frozen-column pattern: one model, one selection)."""

    def __init__(self, table: ParamTable) -> None:
        super().__init__(table)
        self.table = table
        self.setObjectName("param_table_phonemes")
        self.setModel(table.model())
        self.setSelectionModel(table.selectionModel())
        self.setFocusPolicy(QtCore.Qt.FocusPolicy.NoFocus)
        self.verticalHeader().hide()
        self.setHorizontalScrollBarPolicy(QtCore.Qt.ScrollBarPolicy.ScrollBarAlwaysOff)
        self.setVerticalScrollBarPolicy(QtCore.Qt.ScrollBarPolicy.ScrollBarAlwaysOff)
        self.setVerticalScrollMode(table.verticalScrollMode())
        self.setFrameShape(QtWidgets.QFrame.Shape.NoFrame)
        self.setStyleSheet("QTableView { border-right: 1px solid palette(mid); }")
        self.setToolTip(table.toolTip())
        head = self.horizontalHeader()
        head.setSortIndicatorShown(True)
        head.sectionClicked.connect(self._sort)
        table.viewport().stackUnder(self)
        table.horizontalHeader().sectionResized.connect(self._resized)
        table.horizontalHeader().sortIndicatorChanged.connect(
            lambda col, order: self.horizontalHeader().setSortIndicator(col, order))
        table.verticalHeader().sectionResized.connect(
            lambda row, _old, new: self.setRowHeight(row, new))
        self.verticalScrollBar().valueChanged.connect(table.verticalScrollBar().setValue)
        table.verticalScrollBar().valueChanged.connect(self.verticalScrollBar().setValue)
        self.doubleClicked.connect(lambda i: table.select_phoneme_at(i.row()))

    def sync(self) -> None:
        """Only the phoneme column, as wide and high as the table's; the sort shown."""
        t = self.table
        for c in range(1, t.columnCount()):
            self.setColumnHidden(c, True)
        self.setColumnWidth(0, t.columnWidth(0))
        for r in range(t.rowCount()):
            self.setRowHeight(r, t.rowHeight(r))
        head = t.horizontalHeader()
        self.horizontalHeader().setSortIndicator(head.sortIndicatorSection(),
                                                 head.sortIndicatorOrder())
        self.place()

    def place(self) -> None:
        t = self.table
        self.horizontalHeader().setFixedHeight(t.horizontalHeader().height())
        self.setGeometry(t.verticalHeader().width() + t.frameWidth(), t.frameWidth(),
                         t.columnWidth(0), t.viewport().height() + t.horizontalHeader().height())
        self.verticalScrollBar().setValue(t.verticalScrollBar().value())

    def _resized(self, col: int, _old: int, new: int) -> None:
        if col == 0:
            self.setColumnWidth(0, new)
            self.place()

    def _sort(self, col: int) -> None:
        head = self.table.horizontalHeader()
        asc = QtCore.Qt.SortOrder.AscendingOrder
        order = (QtCore.Qt.SortOrder.DescendingOrder
                 if head.sortIndicatorSection() == col and head.sortIndicatorOrder() == asc
                 else asc)
        self.table.sortByColumn(col, order)
        self.sync()


class ParamTable(QtWidgets.QTableWidget):
    """Phonemes x parameters of the selected channel."""

    #: a paste was refused (which cells, and why, in words)
    refused = QtCore.Signal(str)
    #: the caption changed (the channel, or the number of phonemes)
    captionChanged = QtCore.Signal(str)

    def __init__(self, doc: Document, parent: QtWidgets.QWidget | None = None) -> None:
        super().__init__(0, len(PANEL_PARAMS), parent)
        self.doc = doc
        self.setObjectName("param_table")
        self.setHorizontalScrollMode(QtWidgets.QAbstractItemView.ScrollMode.ScrollPerPixel)
        self.verticalHeader().setVisible(False)
        self.setToolTip("parameters of every phoneme on the selected channel, in the units of "
                        "the headers: double-click to edit; red = outside its bounds, amber = "
                        "a free value on a bound; Ctrl+C / Ctrl+V copy and paste tab-separated "
                        "cells with their headers (a spreadsheet's)")
        self._filling = False
        self._cells: dict[tuple[str, str], QtWidgets.QTableWidgetItem] = {}
        self.frozen = _FrozenColumn(self)
        self.horizontalHeader().setSortIndicator(0, QtCore.Qt.SortOrder.AscendingOrder)
        self.itemChanged.connect(self._on_item)
        self.itemDoubleClicked.connect(self._on_double_click)
        doc.changed.connect(self._on_changed)
        doc.boundChanged.connect(lambda *_: self.refresh())
        doc.on_view_change(self.refresh)
        self.refresh()

    def caption(self) -> str:
        """What the table shows: the channel, in words, and how many phonemes."""
        ch = self.doc.channel
        what = CHANNELS.get(ch, "")
        return (f"Channel <b>{ch}</b>" + (f", {what}" if what else "")
                + f": {self.rowCount()} phonemes" if ch else "No channel")

    def refresh(self) -> None:
        doc = self.doc
        self._filling = True
        head = self.horizontalHeader()
        order, direction = head.sortIndicatorSection(), head.sortIndicatorOrder()
        self.setSortingEnabled(False)
        try:
            phon = doc.phonemes()
            cells: dict[tuple[str, str], QtWidgets.QTableWidgetItem] = {}
            self._cells = cells
            self.setRowCount(len(phon))
            self.setColumnCount(len(PANEL_PARAMS) + 1)
            self.setHorizontalHeaderLabels([PHONEME_HEADER, *map(units.header, PANEL_PARAMS)])
            flags = QtCore.Qt.ItemFlag.ItemIsSelectable | QtCore.Qt.ItemFlag.ItemIsEnabled
            for r, ph in enumerate(phon):
                name_item = _PhonemeItem(ph)
                name_item.setFlags(flags)
                name_item.setData(_ROLE_PHONEME, ph)
                self.setItem(r, 0, name_item)
                for c, name in enumerate(PANEL_PARAMS, start=1):
                    v = doc.value(ph, doc.channel, name)
                    item = QtWidgets.QTableWidgetItem()
                    item.setData(_EDIT, units.shown(name, v))
                    item.setData(_ROLE_PHONEME, ph)
                    item.setFlags(flags if doc.locked
                                  else flags | QtCore.Qt.ItemFlag.ItemIsEditable)
                    self._mark(item, ph, name, v)
                    self.setItem(r, c, item)
                    cells[(ph, name)] = item
        finally:
            self.setSortingEnabled(True)
            self.sortByColumn(order, direction)
            self._filling = False
        self.frozen.sync()
        self.captionChanged.emit(self.caption())

    def resizeEvent(self, ev: QtGui.QResizeEvent) -> None:  # noqa: N802 (Qt API)
        super().resizeEvent(ev)
        self.frozen.place()

    def updateGeometries(self) -> None:  # noqa: N802 (Qt API)
        super().updateGeometries()
        if hasattr(self, "frozen"):
            self.frozen.place()

    def moveCursor(self, action: QtWidgets.QAbstractItemView.CursorAction,  # noqa: N802
                   modifiers: QtCore.Qt.KeyboardModifier) -> QtCore.QModelIndex:
        """A cell reached by the keys is scrolled out from under the phoneme column."""
        current = super().moveCursor(action, modifiers)
        hidden = self.visualRect(current).left() - self.columnWidth(0)
        if current.column() > 0 and hidden < 0:
            bar = self.horizontalScrollBar()
            bar.setValue(bar.value() + hidden)
        return current

    def scrollTo(self, index: QtCore.QModelIndex,  # noqa: N802 (Qt API)
                 hint: QtWidgets.QAbstractItemView.ScrollHint = (
                     QtWidgets.QAbstractItemView.ScrollHint.EnsureVisible)) -> None:
        if index.column() > 0:  # the phoneme column is always in view
            super().scrollTo(index, hint)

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
                if item.data(_EDIT) != units.shown(name, v):
                    item.setData(_EDIT, units.shown(name, v))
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
        try:
            v = units.stored(name, float(item.data(_EDIT)))
        except (TypeError, ValueError):
            self.refresh()
            return
        self.set_values([(ph, name, v)])

    def set_values(self, changes: list[tuple[str, str, object]]) -> int:
        """Set (phoneme, parameter, value in the model's unit) cells as one undo step;
        returns how many changed (a value that is not allowed is left as it was, and
        :attr:`refused` says why)."""
        doc = self.doc
        if doc.locked:
            self.refresh()
            return 0
        todo, refused = [], []
        for ph, name, raw in changes:
            try:
                v = check_value(name, raw)
            except ValueError as exc:
                refused.append(f"{name} of {ph}: {exc}")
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
        if refused:
            self.refused.emit("not set: " + "; ".join(refused))
        return len(todo)

    def _on_double_click(self, item: QtWidgets.QTableWidgetItem) -> None:
        if item.column() == 0:
            self.select_phoneme_at(item.row())

    def select_phoneme_at(self, row: int) -> None:
        item = self.item(row, 0)
        if item is not None:
            self.doc.select(phoneme=item.data(_ROLE_PHONEME))

    # -- clipboard --------------------------------------------------------------------------
    def copy_text(self) -> str:
        """The selected cells (the rectangle around them) as tab-separated lines: a header
        line of the columns with their units, each row its phoneme first."""
        idx = self.selectedIndexes()
        if not idx:
            return ""
        rows = sorted({i.row() for i in idx})
        cols = [0, *sorted({i.column() for i in idx} - {0})]
        lines = ["\t".join(self.horizontalHeaderItem(c).text() for c in cols)]
        for r in rows:
            cells = []
            for c in cols:
                it = self.item(r, c)
                v = "" if it is None else it.data(_EDIT)
                cells.append(f"{v:.10g}" if isinstance(v, float) else str(v))
            lines.append("\t".join(cells))
        return "\n".join(lines) + "\n"

    def paste_text(self, text: str) -> int:
        """Tab-separated values in the headers' units (see the module text); returns how
        many values changed, 0 (with :attr:`refused` saying why) if the paste is refused."""
        changes, problems = self._read_paste(text)
        if problems:
            shown = problems[:_MAX_NAMED]
            more = len(problems) - len(shown)
            why = "not pasted: " + "; ".join(shown) + (f"; and {more} more" if more else "")
            QtWidgets.QToolTip.showText(self.viewport().mapToGlobal(QtCore.QPoint()), why, self)
            self.refused.emit(why)
            return 0
        return self.set_values(changes)

    def _read_paste(self, text: str) -> tuple[list[tuple[str, str, float]], list[str]]:
        """The (phoneme, parameter, model value) cells a paste sets, and its problems."""
        grid = [line.split("\t") for line in text.replace("\r\n", "\n").split("\n")]
        while grid and not any(c.strip() for c in grid[-1]):
            grid.pop()
        if not grid:
            return [], []
        problems: list[str] = []
        first = [c.strip() for c in grid[0]]
        named = [units.name_of_header(c) for c in first]
        rows_of = {self.item(r, 0).data(_ROLE_PHONEME): r for r in range(self.rowCount())}
        if not any(map(_number, first)) and (  # a header line: names, not numbers
                PHONEME_HEADER in first or any(n in PANEL_PARAMS for n in named)):
            cols: list[str | None] = []
            for head, n in zip(first, named, strict=True):
                if n == PHONEME_HEADER or (n not in PANEL_PARAMS and not head):
                    cols.append(None)
                elif n not in PANEL_PARAMS:
                    problems.append(f"column {head!r} is not a parameter of the table")
                    cols.append(None)
                else:
                    if not units.header_unit_ok(head):
                        problems.append(f"column {head!r}: {n} is in "
                                        f"{units.unit(n) or 'no unit'} here")
                    cols.append(n)
            key = first.index(PHONEME_HEADER) if PHONEME_HEADER in first else None
            body, r0 = grid[1:], max(self.currentRow(), 0)
            targets = []
            for k, line in enumerate(body):
                if key is not None:
                    ph = line[key].strip() if key < len(line) else ""
                    if ph not in rows_of:
                        problems.append(f"line {k + 2}: no phoneme {ph!r} in the table")
                        continue
                else:
                    if r0 + k >= self.rowCount():
                        break
                    ph = self.item(r0 + k, 0).data(_ROLE_PHONEME)
                targets += [(k + 2, ph, n, cell) for n, cell in zip(cols, line, strict=False)
                            if n is not None]
        else:  # bare values from the current cell down and right
            r0, c0 = max(self.currentRow(), 0), max(self.currentColumn(), 1)
            targets = []
            for k, line in enumerate(grid):
                for dc, cell in enumerate(line):
                    r, c = r0 + k, c0 + dc
                    if r < self.rowCount() and 1 <= c <= len(PANEL_PARAMS):
                        targets.append((k + 1, self.item(r, 0).data(_ROLE_PHONEME),
                                        PANEL_PARAMS[c - 1], cell))
        changes = []
        for line_no, ph, name, cell in targets:
            if not cell.strip():
                continue
            where = f"{name} of {ph} (line {line_no})"
            try:
                v = units.stored(name, float(cell))
            except ValueError:
                problems.append(f"{where}: {cell.strip()!r} is not a number")
                continue
            try:
                check_value(name, v)
            except ValueError as exc:
                problems.append(f"{where}: {exc}")
                continue
            try:
                b = self.doc.bound(ph, self.doc.channel, name)
            except Exception:  # no session bounds for this phoneme
                b = None
            if b is not None and not b.lower <= v <= b.upper:
                problems.append(f"{where}: {units.amount_text(name, v)} is "
                                f"outside its bounds {units.range_text(name, b.lower, b.upper)}")
                continue
            changes.append((ph, name, v))
        return changes, problems

    def keyPressEvent(self, ev: QtGui.QKeyEvent) -> None:  # noqa: N802 (Qt API)
        if ev.matches(QtGui.QKeySequence.StandardKey.Copy):
            QtWidgets.QApplication.clipboard().setText(self.copy_text())
            return
        if ev.matches(QtGui.QKeySequence.StandardKey.Paste):
            self.paste_text(QtWidgets.QApplication.clipboard().text())
            return
        super().keyPressEvent(ev)


class ParamTablePane(QtWidgets.QWidget):
    """The table under its caption (the channel it shows)."""

    def __init__(self, table: ParamTable, parent: QtWidgets.QWidget | None = None) -> None:
        super().__init__(parent)
        self.table = table
        lay = QtWidgets.QVBoxLayout(self)
        lay.setContentsMargins(4, 4, 4, 4)
        lay.setSpacing(3)
        self.label = QtWidgets.QLabel(table.caption())
        self.label.setObjectName("param_table_caption")
        self.label.setToolTip("the table shows the channel selected in the Parameters panel "
                              "or the plots")
        lay.addWidget(self.label)
        lay.addWidget(table, 1)
        table.captionChanged.connect(self.label.setText)
