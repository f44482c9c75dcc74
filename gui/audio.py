"""Audio playback of a recording with a moving cursor, through QtMultimedia when it is there.

QtMultimedia comes with PySide6-Addons and needs the system's audio libraries (PulseAudio,
VA-API); with them and an audio device playback works, otherwise the action is disabled
with a tooltip saying why.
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
        return None, f"Qt Multimedia cannot load: {exc}"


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
            return False, "no audio output device"
        return True, ""

    def playing(self) -> bool:
        return self._timer.isActive()

    def play(self, recording: Recording | None) -> None:
        ok, why = self.can_play(recording)
        if not ok:
            raise UserError(why)
        self.stop()
        import soundfile

        audio = np.asarray(recording.audio, dtype=np.float32)
        peak = float(np.max(np.abs(audio))) if audio.size else 0.0
        if peak > 1.0:
            audio = audio / peak
        fd, tmp = tempfile.mkstemp(suffix=".wav", prefix="coartic-audio-")
        os.close(fd)
        self._tmp = Path(tmp)
        soundfile.write(tmp, audio, int(recording.audio_rate))
        self._t0 = 0.0  # the audio starts with the recording's time axis
        self._output = self.mm.QAudioOutput(self)
        self._player = self.mm.QMediaPlayer(self)
        self._player.setAudioOutput(self._output)
        self._player.setSource(QtCore.QUrl.fromLocalFile(tmp))
        self._player.play()
        self._timer.start()
        self.stateChanged.emit(True)

    def _tick(self) -> None:
        p = self._player
        if p is None:
            return
        if p.playbackState() == self.mm.QMediaPlayer.PlaybackState.StoppedState:
            self.stop()
            return
        self.positionChanged.emit(self._t0 + p.position() / 1000.0)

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
