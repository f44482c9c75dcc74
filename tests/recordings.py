"""Real recordings made longer for the tests and benchmarks that need length (no Qt here)."""

from __future__ import annotations

import dataclasses
from typing import Any

import numpy as np


def tiled_recording(rec: Any, times: int, audio: bool = False) -> Any:
    """The real recording repeated ``times`` times end to end: its channels, sensors and
    labels shifted along, its audio too with ``audio`` (else none)."""
    from core.recording import Segment

    dur = rec.n_frames / rec.rate

    def tile(segs: list) -> list:
        return [Segment(s.label, s.start + k * dur, s.end + k * dur)
                for k in range(times) for s in segs]

    sound = None
    if audio and rec.audio is not None:
        per = int(round(dur * rec.audio_rate))
        one = np.zeros(per, dtype=rec.audio.dtype)
        one[:min(per, len(rec.audio))] = rec.audio[:per]
        sound = np.tile(one, times)
    return dataclasses.replace(
        rec, channels={c: np.tile(v, times) for c, v in rec.channels.items()},
        sensors={k: np.tile(v, (times, 1)) for k, v in rec.sensors.items()},
        phones=tile(rec.phones), words=tile(rec.words), audio=sound,
        rest_override=dict(rec.rest))
