"""The time cursor: a line across every plot (drag it, or click a plot to move it), a readout
of the data and the model at the cursor, and the playback clock that moves it.

The cursor's time lives in the document (:attr:`Document.cursor_time`); everything here
follows :attr:`Document.cursorMoved`. Playback has one clock: the audio player's position
when audio plays, else a :class:`QtCore.QElapsedTimer`, so a recording without audio (or a
machine without an audio output) still plays its cursor.
"""

from __future__ import annotations

from collections.abc import Callable

import numpy as np
import pyqtgraph as pg
from PySide6 import QtCore, QtWidgets

from core.recording import Recording

from .audio import AudioPlayer
from .document import Document
from .plot_items import CURSOR_PEN

TICK_MS = 16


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


class PlaybackClock(QtCore.QObject):
    """Plays a span of the current recording and moves the document's cursor with it."""

    stateChanged = QtCore.Signal(bool)

    def __init__(self, doc: Document, player: AudioPlayer) -> None:
        super().__init__()
        self.doc, self.player = doc, player
        self._elapsed = QtCore.QElapsedTimer()
        self._timer = QtCore.QTimer(self)
        self._timer.setInterval(TICK_MS)
        self._timer.timeout.connect(self._tick)
        self.start = self.end = 0.0
        self.with_audio = False
        player.stateChanged.connect(self._on_player)

    def why_silent(self) -> str:
        """Why the audio cannot sound now ("" when it can)."""
        return self.player.can_play(self.doc.recording)[1]

    def playing(self) -> bool:
        return self._timer.isActive()

    def play(self, start: float, end: float) -> None:
        """Play ``start``..``end`` (s): with sound where it can, else the cursor alone."""
        self.stop()
        rec = self.doc.recording
        if rec is None or end <= start:
            return
        self.start, self.end = float(start), float(end)
        self.with_audio = self.player.can_play(rec)[0]
        if self.with_audio:
            self.player.play(rec, self.start, self.end)
        self._elapsed.start()
        self.doc.set_cursor(self.start)
        self._timer.start()
        self.stateChanged.emit(True)

    def position(self) -> float:
        """The playhead (s): the audio's position, or the elapsed time without audio."""
        if self.with_audio and self.player.playing():
            return self.player.position()
        return self.start + self._elapsed.elapsed() / 1000.0

    def _tick(self) -> None:
        t = self.position()
        if t >= self.end:
            self.doc.set_cursor(self.end)
            self.stop()
            return
        self.doc.set_cursor(t)

    def _on_player(self, playing: bool) -> None:
        if not playing and self.with_audio and self.playing():
            self.doc.set_cursor(self.end)
            self.stop()

    def stop(self) -> None:
        was = self._timer.isActive()
        self._timer.stop()
        if self.with_audio:
            self.with_audio = False
            self.player.stop()
        if was:
            self.stateChanged.emit(False)
