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


def italian_symbols() -> dict[str, str]:
    """Model phoneme -> its Italian SAMPA symbol (the paper's alphabet: ``a``, ``p``, ``S``,
    ...; the first single symbol of the ``sampa-it`` table), ``_`` (MBROLA's) for rest."""
    from core.phonemes import SYMBOL_TABLES

    out: dict[str, str] = {"#": "_"}
    for sym, ph in SYMBOL_TABLES["sampa-it"].items():
        if len(sym) == 1 or sym in ("tS", "dZ", "ts", "dz"):
            out.setdefault(ph, sym)
    return out


def italian_preset(preset: Any) -> Any:
    """A copy of ``preset`` keyed by Italian SAMPA symbols wherever the phoneme has one (the
    others keep their names), with an empty label map."""
    from core.labels import LabelMap

    sym = italian_symbols()
    out = preset.copy()
    out.phonemes = {sym.get(ph, ph): chans for ph, chans in preset.phonemes.items()}
    out.label_map = LabelMap()
    return out


def italian_labels(segments: list, label_map: Any) -> list:
    """The segments relabelled in Italian SAMPA where ``label_map``'s phoneme has a symbol."""
    from core.recording import Segment

    sym = italian_symbols()
    return [Segment(sym.get(label_map(s.label), s.label), s.start, s.end) for s in segments]
