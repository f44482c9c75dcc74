"""Editing the word and phone tiers in place, as Praat's TextGrid editor and EMU-webApp do.

Drag a boundary (the pointer turns into a double arrow over one): it snaps to the nearest
zero crossing of the audio or velocity minimum of the selected channel within
:data:`core.label_edits.SNAP_S`, not with Shift held, and stops at its neighbours. A boundary
both tiers share moves in both. Double-click a segment to rename it in a line edit (Return
sets it, Escape leaves it). The context menu inserts a boundary at the time cursor, deletes
the boundary clicked (merging the segments; the left one's label is kept), renames, and
splits a word into phones. Every edit is one undo step (:class:`gui.commands.SetLabels`);
what cannot be done is said in :attr:`LabelEditor.message` and changes nothing. The edits
themselves are :mod:`core.label_edits`.
"""

from __future__ import annotations

from collections.abc import Callable

import numpy as np
from pyqtgraph.GraphicsScene.mouseEvents import HoverEvent, MouseClickEvent, MouseDragEvent
from PySide6 import QtCore, QtGui, QtWidgets

from core import label_edits as le
from core.label_edits import PHONES, WORDS, LabelEditError, Tiers

from .commands import SetLabels
from .document import Document
from .tiers import TierItem

#: the boundary under the pointer
HOT_PEN = QtGui.QPen(QtGui.QColor(0, 90, 181), 3.0)
HOT_PEN.setCosmetic(True)
ROWS = (PHONES, WORDS)  # the tier item's rows, bottom up


def _singular(tier: str) -> str:
    return "phone" if tier == PHONES else "word"


class EditableTiers(TierItem):
    """The tier pane's item, whose mouse events go to its :class:`LabelEditor`."""

    #: how near a boundary (px) the pointer grabs it
    GRAB_PX = 4.0

    def __init__(self, editor: LabelEditor) -> None:
        super().__init__()
        self.editor = editor
        #: the boundary under the pointer: (tier, time)
        self.hot: tuple[str, float] | None = None

    def tier_at(self, y: float) -> str:
        return ROWS[int(np.clip(np.floor(y), 0, 1))]

    def boundary_near(self, x: float, y: float) -> tuple[str, float] | None:
        """The boundary of the tier under (x, y) nearest x within :attr:`GRAB_PX`, as
        (tier, time), or None."""
        row = int(np.clip(np.floor(y), 0, 1))
        if row >= len(self.rows):
            return None
        starts, ends, _, _ = self.rows[row]
        if not len(starts):
            return None
        b = np.concatenate([starts, ends])
        k = int(np.argmin(np.abs(b - x)))
        per_px = self.pixelWidth() or 1.0  # s per pixel
        return (ROWS[row], float(b[k])) if abs(b[k] - x) <= self.GRAB_PX * per_px else None

    def hoverEvent(self, ev: HoverEvent) -> None:  # noqa: N802 (pyqtgraph API)
        hot = None if ev.isExit() else self.boundary_near(ev.pos().x(), ev.pos().y())
        if hot is None:
            self.unsetCursor()
            super().hoverEvent(ev)
        else:
            self.setCursor(QtCore.Qt.CursorShape.SizeHorCursor)
            self.setToolTip(f"{_singular(hot[0])} boundary at {hot[1]:.3f} s: drag to move "
                            "it (it snaps to a zero crossing or a velocity minimum; hold "
                            "Shift not to snap); right-click for more")
        if hot != self.hot:
            self.hot = hot
            self.update()

    def mouseDragEvent(self, ev: MouseDragEvent) -> None:  # noqa: N802 (pyqtgraph API)
        self.editor.drag(ev, self)

    def mouseClickEvent(self, ev: MouseClickEvent) -> None:  # noqa: N802 (pyqtgraph API)
        pos = ev.pos()
        tier = self.tier_at(pos.y())
        if ev.button() == QtCore.Qt.MouseButton.RightButton:
            ev.accept()
            self.editor.context_menu(tier, pos.x(), ev.screenPos().toPoint())
        elif ev.button() == QtCore.Qt.MouseButton.LeftButton and ev.double():
            tiers = self.editor.tiers()
            k = None if tiers is None else tiers.segment_at(tier, pos.x())
            if k is not None:
                ev.accept()
                self.editor.start_rename(tier, k)

    def paint(self, p: QtGui.QPainter, *args: object) -> None:
        super().paint(p, *args)
        if self.hot is None:
            return
        tier, t = self.hot
        row = ROWS.index(tier)
        tr = p.transform()
        a, b = tr.map(QtCore.QPointF(t, row)), tr.map(QtCore.QPointF(t, row + 1))
        p.save()
        p.resetTransform()
        p.setPen(HOT_PEN)
        p.drawLine(a, b)
        p.restore()


class _LabelLine(QtWidgets.QLineEdit):
    """The in-place editor of a label: Escape leaves it (before the window's shortcuts)."""

    cancelled = QtCore.Signal()

    def event(self, ev: QtCore.QEvent) -> bool:
        if ev.type() == QtCore.QEvent.Type.ShortcutOverride and \
                ev.key() == QtCore.Qt.Key.Key_Escape:
            ev.accept()
            return True
        return super().event(ev)

    def keyPressEvent(self, ev: QtGui.QKeyEvent) -> None:  # noqa: N802 (Qt API)
        if ev.key() == QtCore.Qt.Key.Key_Escape:
            self.cancelled.emit()
            return
        super().keyPressEvent(ev)


class LabelEditor(QtCore.QObject):
    """The label edits of the window's tier pane, as undo steps on the document."""

    #: what an edit did or why it was refused (for the status line)
    message = QtCore.Signal(str)

    def __init__(self, doc: Document, view: QtWidgets.QGraphicsView) -> None:
        super().__init__(view)
        self.doc, self.view = doc, view
        self.item: EditableTiers | None = None
        self.line: _LabelLine | None = None
        self.open_menu: QtWidgets.QMenu | None = None
        #: a drag under way: (tier, the boundary's time at the start, the tiers then, index)
        self._drag: tuple[str, float, Tiers, int] | None = None
        #: the view's update mode before the drag under way (see _hold_view)
        self._mode: QtWidgets.QGraphicsView.ViewportUpdateMode | None = None
        doc.aboutToReset.connect(self.close_line)

    def make_item(self) -> EditableTiers:
        """A new tier item for the pane (the plots are being rebuilt)."""
        self.close_line()
        self._drag = None
        self._hold_view(False)
        self.item = EditableTiers(self)
        return self.item

    def tiers(self) -> Tiers | None:
        rec = self.doc.recording
        return None if rec is None else Tiers.of(rec)

    # -- one edit, one undo step ------------------------------------------------------
    def run(self, edit: Callable[[Tiers], Tiers], text: str) -> bool:
        """Apply ``edit`` to the current recording's tiers as one undo step; a refused edit
        changes nothing and says why. Whether it was done."""
        old = self.tiers()
        if old is None:
            self.message.emit("no recording to edit the labels of")
            return False
        if self.refused_while_locked():
            return False
        try:
            new = edit(old)
        except LabelEditError as exc:
            self.message.emit(f"not done: {exc.message}")
            return False
        self.doc.undo_stack.push(SetLabels(self.doc, self.doc.current, old, new, text))
        self.message.emit(text)
        return True

    def refused_while_locked(self) -> bool:
        """Whether a refinement runs (on these labels): then no edit, and the status line
        says why."""
        if self.doc.locked:
            self.message.emit("the labels cannot be edited while the refinement runs on "
                              "them; cancel it or wait for its proposal")
        return self.doc.locked

    def insert_at_cursor(self, tier: str = PHONES) -> bool:
        """A boundary on ``tier`` at the time cursor; the new right part's label is then
        edited in place (Escape keeps the label it took from the segment split)."""
        t = self.doc.cursor_time
        done = self.run(lambda x: le.insert_boundary(x, tier, t),
                        f"insert a {_singular(tier)} boundary at {t:.3f} s")
        if done:
            k = self.tiers().segment_at(tier, t)
            if k is not None:
                self.start_rename(tier, k)
        return done

    def delete(self, tier: str, t: float) -> bool:
        return self.run(lambda x: le.delete_boundary(x, tier, t),
                        f"delete the {_singular(tier)} boundary at {t:.3f} s "
                        "(the left label kept)")

    def rename(self, tier: str, index: int, label: str) -> bool:
        return self.run(lambda x: le.rename(x, tier, index, label),
                        f"rename {_singular(tier)} {index + 1} to \u201c{label.strip()}\u201d")

    def split(self, index: int, labels: list[str]) -> bool:
        return self.run(lambda x: le.split_word(x, index, labels),
                        f"split word {index + 1} into {' '.join(labels)}")

    def ask_split(self, index: int) -> bool:
        """Ask for the phones of word ``index`` and spread them evenly over it."""
        tiers = self.tiers()
        if tiers is None or not 0 <= index < len(tiers.words):
            return False
        w = tiers.words[index]
        text, ok = QtWidgets.QInputDialog.getText(
            self.view, "Split Word into Phones",
            f"The phones of \u201c{w.label}\u201d ({w.start:.3f}\u2013{w.end:.3f} s), "
            "separated by spaces; they are spread evenly over the word, then drag their "
            "boundaries into place:")
        if not ok:
            return False
        return self.split(index, text.split())

    # -- dragging a boundary ---------------------------------------------------------
    def drag(self, ev: MouseDragEvent, item: EditableTiers) -> None:
        """Move the boundary under the press with the mouse: previewed while the button is
        down, one undo step on release."""
        if ev.button() != QtCore.Qt.MouseButton.LeftButton:
            ev.ignore()
            return
        if ev.isStart():
            down = ev.buttonDownPos()
            hit = item.boundary_near(down.x(), down.y())
            rec = self.doc.recording
            if hit is None or rec is None:
                ev.ignore()  # the view pans
                return
            if self.refused_while_locked():
                ev.accept()  # neither a pan nor a move
                return
            self._drag = (hit[0], hit[1], Tiers.of(rec), self.doc.current)
            self._hold_view(True)
        if self._drag is None:
            ev.ignore()
            return
        ev.accept()
        tier, t, old, index = self._drag
        snap = not ev.modifiers() & QtCore.Qt.KeyboardModifier.ShiftModifier
        new, note = self.moved(old, tier, t, ev.pos().x(), snap)
        if not ev.isFinish():
            item.hot = (tier, new_time(old, new, tier, t))  # drawn with the preview
            self.doc.preview_labels(index, new)
        else:  # drawn once: by the undo step's first redo, or back as it was
            self._drag = None
            self._hold_view(False)
            if new != old:
                text = (f"move the {_singular(tier)} boundary at {t:.3f} s to "
                        f"{new_time(old, new, tier, t):.3f} s")
                self.doc.undo_stack.push(SetLabels(self.doc, index, old, new, text))
                note = note or text
            else:
                self.doc.preview_labels(index, old)
        if note:
            self.message.emit(note)

    def _hold_view(self, dragging: bool) -> None:
        """While a boundary is dragged every channel's model changes: the view repaints the
        one rectangle around what changed rather than clipping each item to the many pieces
        of it (the raster engine strokes through a many-piece clip much slower). And the
        scene looks for no items to hover over: mid-drag none may take the hover (pyqtgraph's
        rule), the tiers highlight the boundary dragged, and the search for the items under
        the pointer took a tenth of each move; the release hovers again."""
        scene = self.view.scene()
        if dragging and self._mode is None:
            self._mode = self.view.viewportUpdateMode()
            self.view.setViewportUpdateMode(
                QtWidgets.QGraphicsView.ViewportUpdateMode.BoundingRectViewportUpdate)
            scene.sendHoverEvents = _no_hover
        elif not dragging and self._mode is not None:
            self.view.setViewportUpdateMode(self._mode)
            self._mode = None
            scene.__dict__.pop("sendHoverEvents", None)

    def moved(self, old: Tiers, tier: str, t: float, x: float, snap: bool
              ) -> tuple[Tiers, str]:
        """The tiers with the boundary at ``t`` dragged to ``x`` (snapped unless not
        ``snap``, stopped at its neighbours) and what to say about it."""
        note = ""
        if snap:
            rec = self.doc.recording
            x, what = le.snap_time(rec, x, self.doc.channel or None)
            note = f"snapped to {what} at {x:.4f} s" if what else ""
        try:
            return le.move_boundary(old, tier, t, x), note
        except LabelEditError as exc:
            return le.move_boundary(old, tier, t, x, clamp=True), f"stopped: {exc.message}"

    # -- the context menu -------------------------------------------------------------
    def menu(self, tier: str, x: float) -> QtWidgets.QMenu:
        """The context menu of ``tier`` at time ``x``."""
        menu = QtWidgets.QMenu(self.view)
        tiers = self.tiers()
        t = self.doc.cursor_time
        menu.addAction(f"Insert {_singular(tier).title()} Boundary at Cursor ({t:.3f} s)",
                       lambda: self.insert_at_cursor(tier))
        near = None if self.item is None else self.item.boundary_near(
            x, ROWS.index(tier) + 0.5)
        delete = menu.addAction("Delete Boundary (Merge; the Left Label Kept)",
                                lambda: self.delete(tier, near[1]))
        delete.setEnabled(near is not None)
        k = None if tiers is None else tiers.segment_at(tier, x)
        rename = menu.addAction("Rename\u2026", lambda: self.start_rename(tier, k))
        rename.setEnabled(k is not None)
        if tier == WORDS:
            split = menu.addAction("Split Word into Phones\u2026", lambda: self.ask_split(k))
            split.setEnabled(k is not None)
        return menu

    def context_menu(self, tier: str, x: float, at: QtCore.QPoint) -> None:
        """The context menu, popped up at ``at`` (screen); kept as :attr:`open_menu`."""
        if self.open_menu is not None:
            self.open_menu.deleteLater()
        self.open_menu = self.menu(tier, x)
        self.open_menu.popup(at)

    # -- renaming in place ------------------------------------------------------------
    def start_rename(self, tier: str, index: int) -> None:
        """A line edit over segment ``index`` of ``tier``, holding its label."""
        tiers, item = self.tiers(), self.item
        if tiers is None or item is None or item.scene() is None:
            return
        self.close_line()
        seg = tiers.tier(tier)[index]
        row = ROWS.index(tier)
        rect = item.mapRectToScene(QtCore.QRectF(seg.start, row, seg.end - seg.start, 1.0))
        box = self.view.mapFromScene(rect).boundingRect()
        line = _LabelLine(seg.label, self.view.viewport())
        line.setAlignment(QtCore.Qt.AlignmentFlag.AlignCenter)
        w = max(box.width(), 70)
        line.setGeometry(int(box.center().x() - w / 2), box.top(), int(w), box.height())
        line.returnPressed.connect(lambda: self._finish_rename(tier, index))
        line.cancelled.connect(self.close_line)
        line.show()
        line.setFocus()
        line.selectAll()
        self.line = line

    def _finish_rename(self, tier: str, index: int) -> None:
        line = self.line
        if line is None:
            return
        tiers = self.tiers()
        if tiers is not None and line.text().strip() == tiers.tier(tier)[index].label:
            self.close_line()  # unchanged: no undo step
        elif self.rename(tier, index, line.text()):
            self.close_line()
        else:
            line.selectAll()  # refused: the editor stays, with what was typed

    def close_line(self) -> None:
        if self.line is not None:
            self.line.hide()
            self.line.deleteLater()
            self.line = None


def _no_hover(ev: object, exitOnly: bool = False) -> None:  # noqa: ARG001, N803 (pyqtgraph's)
    """The scene's hover pass while a boundary is dragged (:meth:`LabelEditor._hold_view`)."""


def new_time(old: Tiers, new: Tiers, tier: str, t: float) -> float:
    """Where the boundary that was at ``t`` on ``tier`` is in ``new``: the first of
    ``new``'s boundaries that ``old`` has none at (:meth:`Tiers.has_boundary`, for all of
    them at once: one by one, each looking the old boundaries up again, they took most of a
    millisecond of each move of a drag)."""
    before, after = old.boundaries(tier), new.boundaries(tier)
    if before.size and after.size:
        after = after[np.min(np.abs(after[:, None] - before[None, :]), axis=1) > le.SAME_S]
    return float(after[0]) if after.size else t
