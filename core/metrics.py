"""How far the model is from the recorded movement, per channel, in mm.

These are the numbers every part of the product reports (the GUI's live error, ``coartic fit``
before/after, ``coartic evaluate``, the refinement's result), computed one way: the model's
trajectory (a displacement from rest, with the preset's speaker profile applied, see
:func:`core.synthesis.trajectory`) plus the recording's rest value of the channel, against the
recorded channel, over the frames where both are finite.

With ``y = data - rest`` (the recorded displacement) and ``M`` the model's displacement over
those frames, :func:`channel_figures` gives

* ``rmse_mm``, ``mae_mm``, ``n``: errors of ``rest + M`` against the data;
* ``corr``: Pearson r of data and model (= of ``y`` and ``M``); NaN when undefined (fewer than
  two frames, or a constant model or constant data);
* ``baseline_rmse_mm``: RMSE of the do-nothing model, the constant rest value (``M = 0``);
* ``adapted``: the least-squares ``offset_mm`` and ``gain`` of ``y ~ offset + gain * M`` with
  the preset frozen (closed form: ``gain = cov(M, y) / var(M)``, ``offset = mean(y) - gain *
  mean(M)``; a constant ``M`` gives ``gain = 1`` and ``offset = mean(y - M)``), and the RMSE
  and MAE of ``rest + offset + gain * M``. When the preset carries a speaker profile, ``M``
  already includes it and the adapted offset and gain are on top of it
  (:meth:`core.preset.SpeakerChannel.then` composes the two).

:func:`pooled_figures` computes the same over the frames of several recordings together (each
with its own rest): one RMSE over all frames, one offset and gain for all; this is what
``coartic adapt`` fits.
"""

from __future__ import annotations

import math
from collections.abc import Iterable, Mapping, Sequence
from dataclasses import dataclass
from typing import Any

import numpy as np

from . import synthesis
from .preset import Preset
from .recording import recording_speech_rate


def _num(v: float) -> float | None:
    return None if math.isnan(v) else float(v)


def _from_num(v: Any) -> float:
    return math.nan if v is None else float(v)


@dataclass(frozen=True)
class Adapted:
    """The least-squares offset (mm) and gain that map the model onto the data, and the
    errors (mm) after them. NaN when there is nothing to compare."""

    rmse_mm: float
    mae_mm: float
    offset_mm: float
    gain: float

    def to_json(self) -> dict[str, Any]:
        """``{"rmse_mm", "mae_mm", "offset_mm", "gain"}``; NaN as null."""
        return {"rmse_mm": _num(self.rmse_mm), "mae_mm": _num(self.mae_mm),
                "offset_mm": _num(self.offset_mm), "gain": _num(self.gain)}

    @classmethod
    def from_json(cls, data: Mapping[str, Any]) -> Adapted:
        return cls(_from_num(data.get("rmse_mm")), _from_num(data.get("mae_mm")),
                   _from_num(data.get("offset_mm")), _from_num(data.get("gain")))


_NO_ADAPTED = Adapted(math.nan, math.nan, math.nan, math.nan)


@dataclass(frozen=True)
class ErrorStats:
    """Errors of one channel: root-mean-square and mean absolute error (mm) over ``n`` frames.

    With ``n == 0`` (nothing to compare) both errors are NaN. The figures of
    :func:`channel_figures` also carry ``corr``, ``baseline_rmse_mm`` and ``adapted`` (see the
    module docstring); :func:`channel_errors` leaves them out (``adapted is None``).
    """

    rmse_mm: float
    mae_mm: float
    n: int
    corr: float = math.nan
    baseline_rmse_mm: float = math.nan
    adapted: Adapted | None = None

    def to_json(self) -> dict[str, Any]:
        """``{"rmse_mm", "mae_mm", "n"}``, and ``"corr"``, ``"baseline_rmse_mm"``,
        ``"adapted"`` when computed; NaN (n = 0, an undefined r) is written as null."""
        out: dict[str, Any] = {"rmse_mm": _num(self.rmse_mm), "mae_mm": _num(self.mae_mm),
                               "n": int(self.n)}
        if self.adapted is not None:
            out["corr"] = _num(self.corr)
            out["baseline_rmse_mm"] = _num(self.baseline_rmse_mm)
            out["adapted"] = self.adapted.to_json()
        return out

    @classmethod
    def from_json(cls, data: Mapping[str, Any]) -> ErrorStats:
        adapted = data.get("adapted")
        return cls(
            _from_num(data.get("rmse_mm")), _from_num(data.get("mae_mm")),
            int(data.get("n", 0)), _from_num(data.get("corr")),
            _from_num(data.get("baseline_rmse_mm")),
            None if adapted is None else Adapted.from_json(adapted),
        )


def _finite_pair(observed: np.ndarray, predicted: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    obs = np.asarray(observed, dtype=float)
    pred = np.asarray(predicted, dtype=float)
    if obs.shape != pred.shape:
        raise ValueError(f"observed {obs.shape} and predicted {pred.shape} differ in shape")
    return obs, pred


def channel_errors(observed: np.ndarray, predicted: np.ndarray) -> ErrorStats:
    """RMSE and MAE (mm) of ``predicted`` against ``observed`` over the frames where both are
    finite (missing samples are NaN and are left out)."""
    obs, pred = _finite_pair(observed, predicted)
    ok = np.isfinite(obs) & np.isfinite(pred)
    n = int(ok.sum())
    if n == 0:
        return ErrorStats(math.nan, math.nan, 0)
    d = pred[ok] - obs[ok]
    return ErrorStats(float(np.sqrt(np.mean(d * d))), float(np.mean(np.abs(d))), n)


def _is_constant(v: np.ndarray) -> bool:
    """True when ``v`` does not vary beyond rounding (a gain or an r is then undefined)."""
    return v.size < 2 or float(np.ptp(v)) <= 1e-9 * max(1.0, float(np.max(np.abs(v))))


def fit_offset_gain(y: np.ndarray, m: np.ndarray) -> tuple[float, float]:
    """Least-squares ``(offset, gain)`` of ``y ~ offset + gain * m`` (finite 1-D arrays of one
    length >= 1); a constant ``m`` gives ``(mean(y - m), 1)``."""
    if _is_constant(m):
        return float(np.mean(y - m)), 1.0
    mc = m - m.mean()
    gain = float(np.dot(mc, y - y.mean()) / np.dot(mc, mc))
    return float(y.mean() - gain * m.mean()), gain


def _pearson(y: np.ndarray, m: np.ndarray) -> float:
    if _is_constant(m) or _is_constant(y):
        return math.nan
    yc, mc = y - y.mean(), m - m.mean()
    r = float(np.dot(yc, mc) / math.sqrt(float(np.dot(yc, yc)) * float(np.dot(mc, mc))))
    return min(1.0, max(-1.0, r))


def channel_figures(
    observed: np.ndarray, predicted: np.ndarray, rest: float | np.ndarray
) -> ErrorStats:
    """All figures of one channel (see the module docstring): ``predicted`` is ``rest + M``
    (what is drawn against the data), ``rest`` the rest value (a number, or one per frame when
    frames of several recordings are pooled). Frames where either is NaN are left out."""
    obs, pred = _finite_pair(observed, predicted)
    rest_arr = np.broadcast_to(np.asarray(rest, dtype=float), obs.shape)
    ok = np.isfinite(obs) & np.isfinite(pred) & np.isfinite(rest_arr)
    n = int(ok.sum())
    if n == 0:
        return ErrorStats(math.nan, math.nan, 0, math.nan, math.nan, _NO_ADAPTED)
    o, p, r = obs[ok], pred[ok], rest_arr[ok]
    d = p - o
    y, m = o - r, p - r
    offset, gain = fit_offset_gain(y, m)
    da = offset + gain * m - y
    return ErrorStats(
        rmse_mm=float(np.sqrt(np.mean(d * d))),
        mae_mm=float(np.mean(np.abs(d))),
        n=n,
        corr=_pearson(y, m),
        baseline_rmse_mm=float(np.sqrt(np.mean(y * y))),
        adapted=Adapted(float(np.sqrt(np.mean(da * da))), float(np.mean(np.abs(da))),
                        offset, gain),
    )


@dataclass(frozen=True)
class ChannelSamples:
    """One channel of one recording as the metrics compare it: the data, ``rest + M`` and the
    rest value (mm), frame by frame."""

    observed: np.ndarray
    predicted: np.ndarray
    rest: float

    def figures(self) -> ErrorStats:
        return channel_figures(self.observed, self.predicted, self.rest)


def pooled_figures(samples: Sequence[ChannelSamples]) -> ErrorStats:
    """The figures of one channel over the frames of several recordings together (each frame
    against its own recording's rest): errors pooled over frames, not means of per-recording
    figures; one offset and gain for all."""
    if not samples:
        return channel_figures(np.zeros(0), np.zeros(0), 0.0)
    obs = np.concatenate([np.asarray(s.observed, dtype=float) for s in samples])
    pred = np.concatenate([np.asarray(s.predicted, dtype=float) for s in samples])
    rest = np.concatenate([np.full(np.shape(s.observed), s.rest, dtype=float) for s in samples])
    return channel_figures(obs, pred, rest)


def pooled_errors(stats: Iterable[ErrorStats]) -> ErrorStats | None:
    """RMSE and MAE over the frames of several recordings, from their per-recording figures
    (exact: weighted by frames); None when no recording has frames. r, baseline and adapted
    figures cannot be pooled from figures: use :func:`pooled_figures` on the samples."""
    use = [s for s in stats if s.n > 0]
    n = sum(s.n for s in use)
    if n == 0:
        return None
    return ErrorStats(math.sqrt(sum(s.n * s.rmse_mm ** 2 for s in use) / n),
                      sum(s.n * s.mae_mm for s in use) / n, n)


def recording_rate(recording: Any, preset: Preset) -> float | None:
    """The speech rate the model takes for a recording (phones/s): the rate the user set for
    it, else that of its non-rest phones under the preset's label map (which decides what is
    a pause). See :func:`core.recording.recording_speech_rate`."""
    return recording_speech_rate(recording, preset.label_map)


def predicted_channel(preset: Preset, recording: Any, channel: str,
                      times: np.ndarray | None = None) -> np.ndarray:
    """F + rest of one channel at the recording's frames (mm): what is drawn against the data;
    at ``times`` (s, any order) instead of the frames when given."""
    rest = float(recording.rest.get(channel, 0.0))
    f = synthesis.trajectory(
        preset, recording.phones, recording.times if times is None else times, channel,
        speech_rate=recording_rate(recording, preset),
    )
    return f + rest


def channel_samples(preset: Preset, recording: Any, channel: str) -> ChannelSamples | None:
    """The data, ``rest + M`` and rest of one channel of ``recording`` (None if it lacks it)."""
    obs = recording.channels.get(channel)
    if obs is None:
        return None
    return ChannelSamples(np.asarray(obs, dtype=float),
                          predicted_channel(preset, recording, channel),
                          float(recording.rest.get(channel, 0.0)))


def recording_errors(
    preset: Preset, recording: Any, channels: Iterable[str] | None = None
) -> dict[str, ErrorStats]:
    """Per-channel figures of ``preset`` on ``recording`` (its own rest values), in mm: errors,
    r, the rest baseline and the adapted errors (:func:`channel_figures`).

    ``channels``: the channels to compare (default: every channel the recording has). A channel
    the recording lacks gives ``n == 0`` and NaN figures.
    """
    names = list(recording.channels) if channels is None else list(channels)
    out: dict[str, ErrorStats] = {}
    for ch in names:
        s = channel_samples(preset, recording, ch)
        out[ch] = pooled_figures([]) if s is None else s.figures()
    return out
