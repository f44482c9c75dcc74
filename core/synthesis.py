"""Trajectories from a preset and a labelled phone sequence: the one path from labels to mm.

Used by the GUI (to draw), the command line (``synth``, ``evaluate``, ``adapt``) and the
metrics (:func:`core.metrics.predicted_channel`); the refinement calls
:func:`core.model.evaluate` on the same :meth:`Preset.segment_params` arrays under jax.

The preset's speaker profile (:attr:`Preset.speaker`) is applied here, in :func:`trajectory`,
and nowhere else: what comes out is ``offset + gain * F`` per channel (the identity when the
preset has no profile). ``speaker=False`` gives the bare model F.
"""

from __future__ import annotations

from collections.abc import Iterable, Sequence
from typing import Protocol

import numpy as np

from . import model
from .preset import IDENTITY, Preset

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
    speech_rate: float | None = None, fast: bool | None = None, speaker: bool = True,
) -> np.ndarray:
    """The trajectory of one channel, as a displacement from rest (mm): the model's F with the
    preset's speaker profile applied (``offset + gain * F``; ``speaker=False``: F alone).
    Empty segments give F = 0."""
    times = np.asarray(times, dtype=float)
    profile = preset.speaker_channel(channel) if speaker else IDENTITY
    if not segments:
        return profile.apply(np.zeros_like(times))
    labels, start, end = segment_arrays(segments)
    p = preset.segment_params(labels, channel, speech_rate)
    if fast is None:
        fast = len(segments) * times.size > FAST_PATH_PAIRS
    if fast:
        f = model.evaluate_fast(times, start, end, p, preset.variant)
    else:
        f = model.evaluate(times, start, end, p, preset.variant)
    return profile.apply(np.asarray(f, dtype=float))


def trajectories(
    preset: Preset, segments: Sequence[Labelled], times: np.ndarray,
    channels: Iterable[str], speech_rate: float | None = None, fast: bool | None = None,
    speaker: bool = True,
) -> dict[str, np.ndarray]:
    """:func:`trajectory` of several channels (displacements from rest, mm, with the speaker
    profile). On the fast path the channels are evaluated in one call (its threads share
    them out)."""
    channels = list(channels)
    times = np.asarray(times, dtype=float)
    if fast is None:
        fast = len(segments) * times.size > FAST_PATH_PAIRS
    if not (fast and segments and len(channels) > 1):
        return {ch: trajectory(preset, segments, times, ch, speech_rate, fast, speaker)
                for ch in channels}
    labels, start, end = segment_arrays(segments)
    p = preset.channels_segment_params(labels, channels, speech_rate)
    out = model.evaluate_fast(times, start, end, p, preset.variant)
    return {ch: (preset.speaker_channel(ch) if speaker else IDENTITY).apply(
        np.asarray(out[i], dtype=float)) for i, ch in enumerate(channels)}
