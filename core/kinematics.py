"""Velocity, acceleration and gesture landmarks of recorded and modelled movements.

Data: derivatives by central differences (:func:`numpy.gradient`, one-sided at the ends of a
run) over each finite run on its own, so a gap (NaN) stays a gap and a run of one sample has
no velocity. The model: differentiated exactly, by forward-mode automatic differentiation
(:func:`jax.jvp`) of :func:`core.model.evaluate_prepared` in the frame times, the very
equations that draw and fit it; a long recording is evaluated in windows of frames, each
with the targets near it and the extents of the whole utterance.

Gesture landmarks follow MVIEW's ``findgest`` convention on the speed ``|v|`` inside a span
(:func:`find_gesture`): the closing movement's peak velocity, the onset where the speed
rises through ``share`` of that peak before it, the maximum constriction at the speed
minimum between closing and release, the release's peak velocity, and the offset where the
speed falls through ``share`` of the release peak after it. A landmark that is not crossed
inside the span is None, and :attr:`Gesture.missing` says why: none is invented.
"""

from __future__ import annotations

import functools
from dataclasses import dataclass
from typing import Any

import numpy as np

from . import model
from .conditioning import finite_runs
from .metrics import recording_rate
from .preset import Preset
from .synthesis import segment_arrays

#: a span whose peak speed is below this (mm/s) holds no movement: no landmarks
MIN_PEAK_SPEED = 1.0
#: frames per window when the model is differentiated (a longer recording is cut into
#: windows of this many frames, each with the targets near it: memory stays bounded)
WINDOW_FRAMES = 1024
#: targets of context on each side of a window of frames (as the fit's windows)
CONTEXT = 12


@dataclass(frozen=True)
class Gesture:
    """Landmarks of one gesture per MVIEW's findgest convention, times in s (None = not found)."""
    onset: float | None             # velocity rises through share × peak before the closing peak
    peak_velocity: float | None     # time of the closing movement's peak velocity
    max_constriction: float | None  # time of the velocity minimum between closing and release
    release: float | None           # time of the release movement's peak velocity
    offset: float | None            # velocity falls through share × release peak after the release
    peak_speed: float | None        # mm/s, |velocity| at peak_velocity
    missing: str = ""               # why some landmarks are None ("" when all were found)

    def landmarks(self) -> dict[str, float | None]:
        """``{"onset", "pv", "max", "release", "offset"}`` -> time (s) or None, in order."""
        return {"onset": self.onset, "pv": self.peak_velocity, "max": self.max_constriction,
                "release": self.release, "offset": self.offset}


# -- data -----------------------------------------------------------------------------------
def _per_run(times: np.ndarray, x: np.ndarray, min_len: int) -> np.ndarray:
    times = np.asarray(times, dtype=float)
    x = np.asarray(x, dtype=float)
    if times.shape != x.shape or x.ndim != 1:
        raise ValueError(f"times {times.shape} and samples {x.shape} must be 1-D of one length")
    out = np.full(x.shape, np.nan)
    for a, b in finite_runs(x):
        if b - a >= min_len:
            out[a:b] = np.gradient(x[a:b], times[a:b])
    return out


def velocity(times: np.ndarray, x: np.ndarray) -> np.ndarray:
    """dx/dt (mm/s) of a sampled series, NaN-safe: central differences within each finite
    run (one-sided at its ends); gaps stay NaN, and so does a run of a single sample."""
    return _per_run(times, x, 2)


def acceleration(times: np.ndarray, x: np.ndarray) -> np.ndarray:
    """d²x/dt² (mm/s²) of a sampled series, NaN-safe: :func:`velocity` of the velocity
    within each finite run; gaps stay NaN, and so do runs shorter than three samples."""
    v = velocity(times, x)
    v[np.isfinite(v) & ~np.isfinite(_per_run(times, x, 3))] = np.nan
    return velocity(times, v)


def tangential_velocity(times: np.ndarray, positions: np.ndarray) -> np.ndarray:
    """The speed (mm/s) of a sensor from its ``(N, k)`` positions: the square root of the
    sum of its axes' squared velocities; NaN wherever an axis has none."""
    pos = np.asarray(positions, dtype=float)
    if pos.ndim == 1:
        pos = pos[:, None]
    v = np.stack([velocity(times, pos[:, k]) for k in range(pos.shape[1])], axis=1)
    return np.sqrt(np.sum(v * v, axis=1))


def sensor_speed(recording: Any, sensor: str) -> np.ndarray:
    """:func:`tangential_velocity` of one of ``recording.sensors`` on its frame times."""
    if sensor not in recording.sensors:
        raise KeyError(f"{recording.path}: no sensor {sensor!r} (has "
                       f"{', '.join(recording.sensors) or 'none'})")
    return tangential_velocity(recording.times, recording.sensors[sensor])


# -- landmarks ------------------------------------------------------------------------------
def _crossing(t: np.ndarray, s: np.ndarray, i: int, level: float, step: int) -> float | None:
    """The time where the speed ``s`` passes ``level`` going from index ``i`` by ``step``
    (linearly interpolated between frames), or None if it stays above it to the end."""
    j = i
    while 0 <= j + step < s.size:
        k = j + step
        if s[k] < level:
            frac = (s[j] - level) / (s[j] - s[k])
            return float(t[j] + frac * (t[k] - t[j]))
        j = k
    return None


def _constriction(s: np.ndarray) -> int:
    """Index of the maximum constriction in a span's speeds: of the speed minima in its
    middle half, the one between the highest closing and release peaks (the deepest valley:
    the largest lower of the two peaks above it); the lowest speed there if it has none."""
    n = s.size
    mid = np.arange(n // 4, n - n // 4)
    before = np.maximum.accumulate(s)
    after = np.maximum.accumulate(s[::-1])[::-1]
    minima = mid[(s[mid] <= s[mid - 1]) & (s[mid] <= s[np.minimum(mid + 1, n - 1)])]
    if minima.size == 0:
        return int(mid[np.argmin(s[mid])])
    depth = np.minimum(before[minima], after[minima]) - s[minima]
    return int(minima[np.argmax(depth)])


def find_gesture(times: np.ndarray, x: np.ndarray, v: np.ndarray,
                 span: tuple[float, float], share: float = 0.2) -> Gesture:
    """The landmarks of the gesture inside ``span`` (s) per MVIEW's findgest, on the speed
    ``|v|`` (mm/s; a signed component velocity or a tangential speed alike).

    The maximum constriction is the speed minimum in the middle half of the span (the span
    is taken around the chosen phone) with the highest peaks on both sides; the closing peak
    is the speed maximum before it in the span, the release peak the maximum after it. Onset
    and offset are where the speed passes ``share`` of the closing and of the release peak,
    before and after them, inside the span.
    ``x`` (the positions) only decides which samples exist: frames where ``x`` or ``v`` is
    NaN are left out. A landmark that is not found is None, with the reason in ``missing``.
    """
    if not 0 < share < 1:
        raise ValueError(f"the share of peak velocity must be between 0 and 1, not {share:g}")
    t = np.asarray(times, dtype=float)
    s = np.abs(np.asarray(v, dtype=float))
    lo, hi = float(span[0]), float(span[1])
    inside = (t >= lo) & (t <= hi) & np.isfinite(s) & np.isfinite(np.asarray(x, dtype=float))
    idx = np.flatnonzero(inside)
    none = dict(onset=None, peak_velocity=None, max_constriction=None, release=None,
                offset=None, peak_speed=None)
    where = f"in {lo:.3f}–{hi:.3f} s"
    if idx.size < 5:
        return Gesture(**none, missing=f"fewer than 5 samples with a velocity {where}")
    # one contiguous stretch: the longest finite run inside the span
    runs = np.split(idx, np.flatnonzero(np.diff(idx) > 1) + 1)
    idx = max(runs, key=len)
    ts, ss = t[idx], s[idx]
    top = float(ss.max())
    if top < MIN_PEAK_SPEED:
        return Gesture(**none, missing=f"no movement {where} (peak speed {top:.2g} mm/s, "
                                       f"below {MIN_PEAK_SPEED:g})")
    m = _constriction(ss)
    why: list[str] = []
    p1 = int(np.argmax(ss[:m + 1]))
    p2 = m + int(np.argmax(ss[m:]))
    peak, rpeak = float(ss[p1]), float(ss[p2])
    g: dict[str, Any] = dict(none)
    g["max_constriction"] = float(ts[m])
    if p1 == m or peak * share <= ss[m]:
        why.append(f"no closing movement before the speed minimum at {ts[m]:.3f} s")
    else:
        g["peak_velocity"], g["peak_speed"] = float(ts[p1]), peak
        g["onset"] = _crossing(ts, ss, p1, share * peak, -1)
        if g["onset"] is None:
            why.append(f"the speed stays above {share:.0%} of its peak before the peak "
                       f"{where}: no onset")
    if p2 == m or rpeak * share <= ss[m]:
        why.append(f"no release movement after the speed minimum at {ts[m]:.3f} s")
    else:
        g["release"] = float(ts[p2])
        g["offset"] = _crossing(ts, ss, p2, share * rpeak, +1)
        if g["offset"] is None:
            why.append(f"the speed stays above {share:.0%} of the release peak after it "
                       f"{where}: no offset")
    if g["peak_velocity"] is None and g["release"] is None:
        g["max_constriction"] = None
    return Gesture(**g, missing="; ".join(why))


# -- the model ------------------------------------------------------------------------------
@functools.cache
def _derivatives_fn() -> Any:
    """F, dF/dt and d²F/dt² at the frame times, compiled once per array shape."""
    import jax

    from . import solvers  # noqa: F401 - jax in float64, as the fit runs it

    jnp = jax.numpy

    def derivs(times, t_i, h_bw, h_fw, p):
        def f(t):
            return model.evaluate_prepared(t, t_i, h_bw, h_fw, p, xp=jnp)

        def f_and_v(t):
            return jax.jvp(f, (t,), (jnp.ones_like(t),))

        (f0, v0), (_, a0) = jax.jvp(f_and_v, (times,), (jnp.ones_like(times),))
        return f0, v0, a0

    return jax.jit(derivs)


def _padded(n: int, step: int = 256) -> int:
    return max(step, -(-n // step) * step)


#: how far (s) past the last target the padding targets of a window lie
_FAR_S = 1e3


def _window_targets(t_i: np.ndarray, h_bw: np.ndarray, h_fw: np.ndarray,
                    p: dict[str, np.ndarray], j0: int, j1: int) -> tuple:
    """Targets ``j0:j1`` padded to a multiple of 64 (so that windows share their compiled
    function): the padding targets lie :data:`_FAR_S` past the last one, with the least
    magnitude ``a`` and shape off, so their weight is nil and its derivatives finite."""
    n = j1 - j0
    size = _padded(n, 64)
    pad = size - n

    def grow(v: np.ndarray, fill: float | None) -> np.ndarray:
        tail = np.full(pad, v[j1 - 1] if fill is None else fill)
        return np.concatenate([v[j0:j1], tail])

    last = float(t_i[j1 - 1])
    fills = {"a": 1e-300, "b_bw": 0.0, "b_fw": 0.0}
    return (grow(t_i, last + _FAR_S), grow(h_bw, np.inf), grow(h_fw, np.inf),
            {k: grow(v, fills.get(k)) for k, v in p.items()})


def model_kinematics(preset: Preset, recording: Any, channel: str
                     ) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """The model's trajectory, velocity and acceleration on the recording's frame times,
    differentiated exactly from the model's equations (not finite differences).

    The trajectory is what is drawn against the data (:func:`core.metrics.predicted_channel`:
    rest + the speaker profile's ``offset + gain F``), in mm, the velocity in mm/s and the
    acceleration in mm/s² (the profile's gain applied to F's derivatives)."""
    times = np.asarray(recording.times, dtype=float)
    rest = float(recording.rest.get(channel, 0.0))
    profile = preset.speaker_channel(channel)
    n_frames = times.size
    if not recording.phones or n_frames == 0:
        f = profile.apply(np.zeros(n_frames))
        return f + rest, np.zeros(n_frames), np.zeros(n_frames)
    labels, start, end = segment_arrays(recording.phones)
    p = preset.segment_params(labels, channel, recording_rate(recording, preset))
    p = {k: np.asarray(val, dtype=float) for k, val in p.items()}
    t_i, h_bw, h_fw = model.prepare(start, end, p, preset.variant)
    fn = _derivatives_fn()
    n = t_i.size
    out = np.empty((3, n_frames))
    if n_frames <= WINDOW_FRAMES:  # one window, every target
        chunks = [(0, n_frames, 0, n)]
    else:
        chunks = []
        for a in range(0, n_frames, WINDOW_FRAMES):
            b = min(a + WINDOW_FRAMES, n_frames)
            j0 = int(np.searchsorted(t_i, times[a], side="left")) - CONTEXT
            j1 = int(np.searchsorted(t_i, times[b - 1], side="right")) + CONTEXT
            chunks.append((a, b, max(j0, 0), min(j1, n)))
    for a, b, j0, j1 in chunks:  # every window as long as the longest: one compiled shape
        size = _padded(b - a) if len(chunks) == 1 else WINDOW_FRAMES
        tt = np.full(size, times[b - 1])
        tt[:b - a] = times[a:b]
        res = fn(tt, *_window_targets(t_i, h_bw, h_fw, p, j0, j1))
        out[:, a:b] = np.asarray(res)[:, :b - a]
    f, v, acc = out
    return profile.apply(f) + rest, profile.gain * v, profile.gain * acc
