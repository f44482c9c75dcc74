"""The time cursor: a line across every plot (drag it, or click a plot to move it) and a
readout of the data and the model at the cursor.

The cursor's time lives in the document (:attr:`Document.cursor_time`); everything here
follows :attr:`Document.cursorMoved`; playback moves it (:class:`gui.audio.PlaybackClock`).
"""

from __future__ import annotations

from collections.abc import Callable

import numpy as np
import pyqtgraph as pg
from PySide6 import QtCore, QtWidgets

from core.recording import Recording

from .document import Document
from .plot_items import CURSOR_PEN


class CursorLines(QtCore.QObject):
    """One vertical line per plot at the document's cursor; dragging any line moves it."""

    def __init__(self, doc: Document, plots: list[pg.PlotItem]) -> None:
        super().__init__()
        self.doc = doc
        self.lines: list[pg.InfiniteLine] = []
        for p in plots:
            line = pg.InfiniteLine(doc.cursor_time, angle=90, pen=CURSOR_PEN, movable=True,
                                   hoverPen=pg.mkPen((255, 60, 60), width=3))
            line.setZValue(60)
            line.setToolTip("time cursor: drag it, or click a plot to move it")
            line.sigDragged.connect(self._on_drag)
            p.addItem(line, ignoreBounds=True)
            self.lines.append(line)
        doc.cursorMoved.connect(self.show)

    def _on_drag(self, line: pg.InfiniteLine) -> None:
        self.doc.set_cursor(float(line.value()))

    def show(self, t: float) -> None:
        for line in self.lines:
            if line.value() != t:
                line.setValue(t)


def values_at(recording: Recording, t: float, models: dict[str, np.ndarray],
              ) -> dict[str, tuple[float | None, float | None]]:
    """Per channel, (recorded, model) at the frame nearest to ``t`` (None where missing)."""
    times = np.asarray(recording.times)
    k = int(np.clip(np.searchsorted(times, t), 0, len(times) - 1))
    if k > 0 and abs(times[k - 1] - t) <= abs(times[k] - t):
        k -= 1
    out: dict[str, tuple[float | None, float | None]] = {}
    for ch, data in recording.channels.items():
        if data is None:
            continue
        d = float(data[k])
        m = models.get(ch)
        out[ch] = (d if np.isfinite(d) else None,
                   None if m is None or k >= len(m) else float(m[k]))
    return out


def _mm(v: float | None) -> str:
    return "\u2013" if v is None else f"{v:.2f}"


class CursorReadout(QtWidgets.QLabel):
    """Time, and per channel the recorded and the model value, at the cursor."""

    def __init__(self, doc: Document, models: Callable[[], dict[str, np.ndarray]]) -> None:
        super().__init__()
        self.doc, self.models = doc, models
        self.setObjectName("cursor_readout")
        self.setStyleSheet("background: white; padding: 2px 8px; font-size: 9pt")
        self.setToolTip("at the time cursor: recorded / model value per channel (mm)")
        self.values: dict[str, tuple[float | None, float | None]] = {}
        doc.cursorMoved.connect(lambda _t: self.refresh())
        doc.changed.connect(lambda *_: self.refresh())
        doc.recordingsChanged.connect(self.refresh)

    def refresh(self) -> None:
        rec, t = self.doc.recording, self.doc.cursor_time
        if rec is None:
            self.values = {}
            self.setText("")
            return
        self.values = values_at(rec, t, self.models())
        seg = next((s for s in rec.phones if s.start <= t < s.end), None)
        where = f" in {seg.label}" if seg is not None else ""
        parts = [f"<b>{t:.3f} s</b>{where}"] + [
            f"{ch} <span style='color:#282828'>{_mm(d)}</span>/"
            f"<span style='color:#005ab5'>{_mm(m)}</span>"
            for ch, (d, m) in self.values.items()]
        self.setText(" &nbsp; ".join(parts))
