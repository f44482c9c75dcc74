"""Audio playback of a recording with a moving cursor, through QtMultimedia when it is there.

QtMultimedia comes with PySide6-Addons and needs the system's audio libraries (PulseAudio,
VA-API); with them and an audio device the sound plays, otherwise :meth:`can_play` says why
in words. :class:`PlaybackClock` moves the document's time cursor from one clock: the
player's position when the sound plays, else a ``QElapsedTimer``, so a recording without
audio (or a machine without an audio output) still plays its cursor.
"""

from __future__ import annotations

import os
import tempfile
from pathlib import Path
from types import ModuleType
from typing import TYPE_CHECKING

import numpy as np
from PySide6 import QtCore

from core.errors import UserError
from core.recording import Recording

from .document import Document

if TYPE_CHECKING:  # loaded by _multimedia(), when the system's libraries are there
    from PySide6.QtMultimedia import QAudioOutput, QMediaPlayer


def _multimedia() -> tuple[ModuleType | None, str]:
    """QtMultimedia, or None and why not (not installed, or a system library missing)."""
    try:
        from PySide6 import QtMultimedia

        return QtMultimedia, ""
    except ModuleNotFoundError:
        return None, "Qt Multimedia is not installed (pip install PySide6-Addons)"
    except ImportError as exc:  # e.g. libpulse.so.0 or libva-drm.so.2 missing
        lib = str(exc).split(":")[0]
        return None, (f"a system library Qt Multimedia needs is missing ({lib}); install it "
                      f"with the system's package manager")


class AudioPlayer(QtCore.QObject):
    """Plays a recording's audio; emits the recording time (s) of the playhead."""

    positionChanged = QtCore.Signal(object)
    stateChanged = QtCore.Signal(bool)

    def __init__(self, parent: QtCore.QObject | None = None) -> None:
        super().__init__(parent)
        self.mm, self._why_not = _multimedia()
        self._player: QMediaPlayer | None = None
        self._output: QAudioOutput | None = None
        self._tmp: Path | None = None
        self._t0 = 0.0
        self._timer = QtCore.QTimer(self)
        self._timer.setInterval(30)
        self._timer.timeout.connect(self._tick)

    def can_play(self, recording: Recording | None) -> tuple[bool, str]:
        if recording is None or recording.audio is None:
            return False, "this recording has no audio"
        if self.mm is None:
            return False, self._why_not
        try:
            devices = self.mm.QMediaDevices.audioOutputs()
        except Exception:  # pragma: no cover - backend specific
            devices = []
        if not devices:
            return False, "no audio output device (no sound card or sound server found)"
        return True, ""

    def playing(self) -> bool:
        return self._timer.isActive()

    def play(self, recording: Recording | None, start: float | None = None,
             end: float | None = None) -> None:
        """Play the audio of ``recording`` from ``start`` to ``end`` (s, on its time axis;
        the whole recording by default)."""
        ok, why = self.can_play(recording)
        if not ok:
            raise UserError(why)
        self.stop()
        import soundfile

        rate = float(recording.audio_rate)
        t0 = float(recording.t0)
        start = t0 if start is None else max(float(start), t0)
        i0 = int(round((start - t0) * rate))
        i1 = len(recording.audio) if end is None else int(round((float(end) - t0) * rate))
        audio = np.asarray(recording.audio[i0:max(i1, i0 + 1)], dtype=np.float32)
        peak = float(np.max(np.abs(recording.audio))) if audio.size else 0.0
        if peak > 1.0:
            audio = audio / peak
        fd, tmp = tempfile.mkstemp(suffix=".wav", prefix="coartic-audio-")
        os.close(fd)
        self._tmp = Path(tmp)
        soundfile.write(tmp, audio, int(rate))
        self._t0 = t0 + i0 / rate  # the file's first sample on the recording's time axis
        self._output = self.mm.QAudioOutput(self)
        self._player = self.mm.QMediaPlayer(self)
        self._player.setAudioOutput(self._output)
        self._player.setSource(QtCore.QUrl.fromLocalFile(tmp))
        self._player.play()
        self._timer.start()
        self.stateChanged.emit(True)

    def position(self) -> float:
        """The playhead on the recording's time axis (s)."""
        p = self._player
        return self._t0 + (0.0 if p is None else p.position() / 1000.0)

    def _tick(self) -> None:
        p = self._player
        if p is None:
            return
        if p.playbackState() == self.mm.QMediaPlayer.PlaybackState.StoppedState:
            self.stop()
            return
        self.positionChanged.emit(self.position())

    def stop(self) -> None:
        was = self._timer.isActive()
        self._timer.stop()
        if self._player is not None:
            self._player.stop()
            self._player.deleteLater()
            self._player = None
        if self._tmp is not None:
            self._tmp.unlink(missing_ok=True)
            self._tmp = None
        if was:
            self.positionChanged.emit(None)
            self.stateChanged.emit(False)


#: the playback clock's tick (ms): the cursor moves at the screen's rate
TICK_MS = 16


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
        """The playhead (s): the audio's position, or the elapsed time without audio; never
        past the end of what is played (where a late tick puts the cursor)."""
        if self.with_audio and self.player.playing():
            return min(self.player.position(), self.end)
        return min(self.start + self._elapsed.elapsed() / 1000.0, self.end)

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
