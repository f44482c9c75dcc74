"""Trajectories from a preset and a labelled phone sequence: the one path from labels to mm.

Used by the GUI (to draw), the command line (``synth``, ``evaluate``) and the refinement (which
calls :func:`core.model.evaluate` on the same :meth:`Preset.segment_params` arrays under jax).
"""

from __future__ import annotations

from collections.abc import Iterable, Sequence
from typing import Protocol

import numpy as np

from . import model
from .preset import Preset

#: Above this many segment x frame pairs the fast path pays off over the dense formula.
FAST_PATH_PAIRS = 2_000_000


class Labelled(Protocol):
    label: str
    start: float
    end: float


def segment_arrays(segments: Sequence[Labelled]) -> tuple[list[str], np.ndarray, np.ndarray]:
    """(labels, start, end) of time-ordered segments."""
    labels = [s.label for s in segments]
    start = np.asarray([s.start for s in segments], dtype=float)
    end = np.asarray([s.end for s in segments], dtype=float)
    return labels, start, end


def trajectory(
    preset: Preset, segments: Sequence[Labelled], times: np.ndarray, channel: str,
    speech_rate: float | None = None, fast: bool | None = None,
) -> np.ndarray:
    """F(t) of one channel, as a displacement from rest (mm). Empty segments give zeros."""
    times = np.asarray(times, dtype=float)
    if not segments:
        return np.zeros_like(times)
    labels, start, end = segment_arrays(segments)
    p = preset.segment_params(labels, channel, speech_rate)
    if fast is None:
        fast = len(segments) * times.size > FAST_PATH_PAIRS
    if fast:
        return model.evaluate_fast(times, start, end, p, preset.variant)
    return model.evaluate(times, start, end, p, preset.variant)


def trajectories(
    preset: Preset, segments: Sequence[Labelled], times: np.ndarray,
    channels: Iterable[str], speech_rate: float | None = None, fast: bool | None = None,
) -> dict[str, np.ndarray]:
    """F(t) of several channels (displacements from rest, mm). On the fast path the channels
    are evaluated in one call (its threads share them out)."""
    channels = list(channels)
    times = np.asarray(times, dtype=float)
    if fast is None:
        fast = len(segments) * times.size > FAST_PATH_PAIRS
    if not (fast and segments and len(channels) > 1):
        return {ch: trajectory(preset, segments, times, ch, speech_rate, fast)
                for ch in channels}
    labels, start, end = segment_arrays(segments)
    per = [preset.segment_params(labels, ch, speech_rate) for ch in channels]
    p = {k: np.stack([q[k] for q in per]) for k in per[0]}
    out = model.evaluate_fast(times, start, end, p, preset.variant)
    return {ch: out[i] for i, ch in enumerate(channels)}
