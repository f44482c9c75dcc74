"""How far the model is from the recorded movement: RMSE and MAE in mm, per channel.

These are the numbers every part of the product reports (the GUI's live error, ``coartic fit``
before/after, ``coartic evaluate``, the refinement's result), computed one way: the model's
trajectory F (a displacement from rest) plus the recording's rest value of the channel,
against the recorded channel, over the frames where both are finite.
"""

from __future__ import annotations

import math
from collections.abc import Iterable, Mapping
from dataclasses import dataclass
from typing import Any

import numpy as np

from . import synthesis
from .preset import Preset
from .recording import speech_rate


@dataclass(frozen=True)
class ErrorStats:
    """Errors of one channel: root-mean-square and mean absolute error (mm) over ``n`` frames.

    With ``n == 0`` (nothing to compare) both errors are NaN.
    """

    rmse_mm: float
    mae_mm: float
    n: int

    def to_json(self) -> dict[str, Any]:
        """``{"rmse_mm", "mae_mm", "n"}``; NaN errors (n = 0) are written as null."""
        return {
            "rmse_mm": None if math.isnan(self.rmse_mm) else float(self.rmse_mm),
            "mae_mm": None if math.isnan(self.mae_mm) else float(self.mae_mm),
            "n": int(self.n),
        }

    @classmethod
    def from_json(cls, data: Mapping[str, Any]) -> ErrorStats:
        def num(v: Any) -> float:
            return math.nan if v is None else float(v)

        return cls(num(data.get("rmse_mm")), num(data.get("mae_mm")), int(data.get("n", 0)))


def channel_errors(observed: np.ndarray, predicted: np.ndarray) -> ErrorStats:
    """RMSE and MAE (mm) of ``predicted`` against ``observed`` over the frames where both are
    finite (missing samples are NaN and are left out)."""
    obs = np.asarray(observed, dtype=float)
    pred = np.asarray(predicted, dtype=float)
    if obs.shape != pred.shape:
        raise ValueError(f"observed {obs.shape} and predicted {pred.shape} differ in shape")
    ok = np.isfinite(obs) & np.isfinite(pred)
    n = int(ok.sum())
    if n == 0:
        return ErrorStats(math.nan, math.nan, 0)
    d = pred[ok] - obs[ok]
    return ErrorStats(float(np.sqrt(np.mean(d * d))), float(np.mean(np.abs(d))), n)


def recording_rate(recording: Any, preset: Preset) -> float | None:
    """The speech rate of a recording: phones/s over its non-rest phones, under the preset's
    label map (which decides what is a pause)."""
    return speech_rate(recording.phones, preset.label_map)


def predicted_channel(preset: Preset, recording: Any, channel: str) -> np.ndarray:
    """F + rest of one channel at the recording's frames (mm): what is drawn against the data."""
    rest = float(recording.rest.get(channel, 0.0))
    f = synthesis.trajectory(
        preset, recording.phones, recording.times, channel,
        speech_rate=recording_rate(recording, preset),
    )
    return f + rest


def recording_errors(
    preset: Preset, recording: Any, channels: Iterable[str] | None = None
) -> dict[str, ErrorStats]:
    """Per-channel errors of ``preset`` on ``recording`` (its own rest values), in mm.

    ``channels``: the channels to compare (default: every channel the recording has). A channel
    the recording lacks gives ``ErrorStats(nan, nan, 0)``.
    """
    names = list(recording.channels) if channels is None else list(channels)
    out: dict[str, ErrorStats] = {}
    for ch in names:
        obs = recording.channels.get(ch)
        if obs is None:
            out[ch] = ErrorStats(math.nan, math.nan, 0)
            continue
        out[ch] = channel_errors(obs, predicted_channel(preset, recording, ch))
    return out
