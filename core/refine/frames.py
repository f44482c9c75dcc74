"""A refinement's data as padded arrays: recordings in windows and in buckets of similar
length, their segments, frames and observations.

A long recording is fitted in windows (:func:`windows`), so that memory is bounded by a
window. The pieces are sorted by length into a few buckets (:func:`buckets`), and within a
bucket padded to the same number of segments and frames (padding segments carry no weight,
padded frames have a zero mask): the compiled functions map over each bucket's pieces and
compile once whatever their number, and a short utterance is not padded to the longest one's
size (the cost of a piece grows with its frames times its segments). A :class:`ProblemShape`
pads to at least given sizes, so that problems on other recordings (the folds of a
cross-validation) share their compiled functions.
"""

from __future__ import annotations

import dataclasses
import math
from collections.abc import Mapping, Sequence
from itertools import pairwise
from typing import Any, NamedTuple

import numpy as np

from .. import metrics
from ..options import RefineOptions
from ..preset import Preset
from ..recording import MAX_SPEECH_RATE, Recording

#: spacing (s) of the padding segments past a recording's last one
FAR = 1e300


class Shared(NamedTuple):
    """The recordings' padded segments and frames, the same for every row: every field but
    ``rows`` a tuple with one array per bucket of recordings.

    ``times`` (R_b, N_b); ``start``, ``end``, ``ph`` (phoneme index), ``valid`` (R_b, n_b);
    ``drate`` (R_b,) speech rate minus the preset's reference; ``speaker`` (R_b, S): which
    speaker each recording is (one-hot; padding recordings none), whose offset it shares.
    The residuals are the buckets' flattened (R_b * N_b) ones one after the other
    (:attr:`Problem.rows` says which are frames that exist)."""

    times: Any
    start: Any
    end: Any
    ph: Any
    valid: Any
    drate: Any
    speaker: Any


class ProblemShape(NamedTuple):
    """The array sizes of a prepared problem, which decide what is compiled: problems of one
    shape (and one set of free parameter names) share their compiled functions. A
    :func:`prepare_problem` given a shape pads its arrays to at least these sizes: the
    phonemes of its table (``inventory``, every phoneme a table may name), ``params`` (P),
    and per bucket ``recordings`` (the fitted pieces, a long recording's windows each one),
    ``frames`` and ``segments`` per piece; and ``speakers`` (S). Given ``frames``, a
    problem's pieces go into the first bucket long enough for them (the last takes the
    rest); empty = buckets of its own."""

    inventory: tuple[str, ...] = ()
    params: int = 1
    recordings: tuple[int, ...] = ()
    frames: tuple[int, ...] = ()
    segments: tuple[int, ...] = ()
    speakers: int = 1

    def cover(self, other: ProblemShape) -> ProblemShape:
        """The smallest shape that holds both (of one bucketing: the same ``frames``, or
        one of them without buckets)."""
        def per_bucket(a: tuple[int, ...], b: tuple[int, ...]) -> tuple[int, ...]:
            if not a or not b:
                return a or b
            if len(a) != len(b):
                raise ValueError("shapes of different bucketings do not cover each other")
            return tuple(max(x, y) for x, y in zip(a, b, strict=True))

        return ProblemShape(
            tuple(sorted(set(self.inventory) | set(other.inventory))),
            max(self.params, other.params), per_bucket(self.recordings, other.recordings),
            per_bucket(self.frames, other.frames), per_bucket(self.segments, other.segments),
            max(self.speakers, other.speakers))


#: a recording with more segments than this is fitted in windows of this many segments
WINDOW = 300
#: segments of context on each side of a window: they shape the trajectory inside it
#: (the dominance of a target a few segments away is not yet negligible) but have no frames
CONTEXT = 12


def windows(recording: Recording, speech_rate: float | None = None) -> list[Recording]:
    """A long recording as windows of :data:`WINDOW` segments for the fit, so that its
    memory is bounded by a window and not by the recording: each window has the frames of
    its own segments (every frame in exactly one window) and :data:`CONTEXT` segments of
    context on each side; all keep the recording's rest and its speech rate
    (``speech_rate``, as the model takes it for the whole recording: a window's own labels
    would give another). Shorter recordings: themselves. The speaker offset of a windowed
    recording is fitted per window."""
    phones = recording.phones
    if len(phones) <= WINDOW:
        return [recording]
    out = []
    times = recording.times
    for a in range(0, len(phones), WINDOW):
        b = min(a + WINDOW, len(phones))
        t_lo = -math.inf if a == 0 else phones[a].start
        t_hi = math.inf if b == len(phones) else phones[b].start
        inside = np.flatnonzero((times >= t_lo) & (times < t_hi))
        if inside.size == 0:
            continue
        i0, i1 = int(inside[0]), int(inside[-1]) + 1
        out.append(dataclasses.replace(
            recording, t0=float(times[i0]), channels={c: v[i0:i1] for c, v in
                                                      recording.channels.items()},
            sensors={}, audio=None, phones=phones[max(0, a - CONTEXT): b + CONTEXT],
            words=[], rest_override=dict(recording.rest),
            rate_override=recording.rate_override if speech_rate is None
            or not 0 < speech_rate <= MAX_SPEECH_RATE else speech_rate))
    return out


def frame_step(recording: Any, max_rate_hz: float | None) -> int:
    """Every how many frames the fit uses (see ``RefineOptions.max_rate_hz``)."""
    times = np.asarray(recording.times, float)
    if max_rate_hz is None or times.size <= 1:
        return 1
    rate = float(getattr(recording, "rate", 0.0) or 1.0 / np.median(np.diff(times)))
    return max(1, int(math.floor(rate / max_rate_hz + 1e-9)))


#: recordings (or windows of a long one) evaluated together; more are taken in turn, in
#: groups of about this many, so that memory is bounded by a group and not by the recording
#: count
RECORDINGS_AT_ONCE = 8
#: ... and at most this many frames x segments in a group (each of the model's (frames,
#: segments) arrays of a group is then at most 16 MB): a long recording's windows, of
#: thousands of frames each, go two at a time, short utterances eight
CELLS_AT_ONCE = 1 << 21


def group_limit(cells: int) -> int:
    """The most recordings of ``cells`` frames x segments each evaluated together."""
    return max(1, min(RECORDINGS_AT_ONCE, CELLS_AT_ONCE // max(cells, 1)))


def at_once(n: int, cells: int = 0) -> int:
    """How many of ``n`` recordings of ``cells`` frames x segments each are evaluated
    together: all of them up to :func:`group_limit`, else the group size from the limit
    down to 5/8 of it that needs the fewest padding recordings to fill the last group (the
    largest of those)."""
    most = group_limit(cells)
    if n <= most:
        return n
    return min(range(most, (most * 5 - 1) // 8, -1), key=lambda b: -n % b)


def padded_count(n: int, cells: int = 0) -> int:
    """The recordings a bucket of ``n`` is padded to: ``n`` when they are evaluated all at
    once, else a multiple of :func:`at_once`."""
    b = at_once(n, cells)
    return -(-n // b) * b


#: at most this many buckets of recordings of similar length; a bucket of fewer than
#: :data:`BUCKET_SIZE` recordings is not worth its own compiled loop. Each bucket is one
#: more copy of the model in every compiled function, and the compile time grows with them:
#: on 50 SYNTHETIC utterances (bench/corpus_scale.py's) the solver's two functions took
#: 98 s to compile with 4 buckets and 28 s with 1; on 100, within the same time cap, 2 buckets
#: did 92 evaluations, 4 did 68 and 1 did 62 (a short utterance padded to the longest)
MAX_BUCKETS = 2
BUCKET_SIZE = 12


def buckets(frames: Sequence[int], edges: Sequence[int] = (),
            segments: Sequence[int] | None = None) -> list[list[int]]:
    """The indices of pieces with ``frames`` frames, sorted into buckets of similar length:
    with ``edges``, each into the first bucket with at least that many frames (the last
    bucket takes the rest); else as many as :data:`MAX_BUCKETS` and :data:`BUCKET_SIZE`
    allow, the pieces sorted by length and cut where the buckets' padded cells (pieces x
    the most frames x the most ``segments`` of a bucket, what the model evaluates) are
    fewest (:func:`_cut`). Within a bucket the pieces keep their order."""
    order = sorted(range(len(frames)), key=lambda i: (frames[i], i))
    if edges:
        out: list[list[int]] = [[] for _ in edges]
        for i in order:
            b = next((k for k, e in enumerate(edges) if frames[i] <= e), len(edges) - 1)
            out[b].append(i)
    else:
        n = max(1, min(MAX_BUCKETS, len(order) // BUCKET_SIZE))
        sizes = np.asarray([frames[i] for i in order], float)
        segs = sizes if segments is None else np.asarray([segments[i] for i in order], float)
        cuts = [0, len(order)]
        while len(cuts) - 1 < n:  # cut the bucket whose cut saves the most
            found = [(*_cut(sizes[a:b], segs[a:b]), a) for a, b in pairwise(cuts)]
            _saved, at, a = max(found, key=lambda f: f[0])
            if at is None:
                break
            cuts = sorted([*cuts, a + at])
        out = [order[a:b] for a, b in pairwise(cuts)]
    return [sorted(members) for members in out]  # each in the recordings' order


def _cut(frames: np.ndarray, segments: np.ndarray) -> tuple[float, int | None]:
    """Where to cut pieces sorted by ``frames`` in two (each side at least
    :data:`BUCKET_SIZE`) for the fewest padded cells, and the cells saved (None: no cut)."""
    R = frames.size
    if R < 2 * BUCKET_SIZE:
        return -1.0, None
    k = np.arange(BUCKET_SIZE, R - BUCKET_SIZE + 1)
    head = np.maximum.accumulate(segments)  # the most segments of pieces [0, k)
    tail = np.maximum.accumulate(segments[::-1])[::-1]  # ... of pieces [k, R)
    cells = k * frames[k - 1] * head[k - 1] + (R - k) * frames[-1] * tail[k]
    best = int(np.argmin(cells))
    return float(R * frames[-1] * head[-1] - cells[best]), int(k[best])


def segments(recs: Sequence[Any], phon_lists: Sequence[Sequence[str]],
              ph_index: Mapping[str, int], preset: Preset, options: RefineOptions,
              shape: ProblemShape, speakers: Sequence[str]
              ) -> tuple[Shared, list[int], list[list[int]], np.ndarray]:
    """The recordings' segments and (decimated) frames in buckets (:func:`buckets`), each
    padded (to at least ``shape``: the recordings past the real ones have no segments and
    no frames), with each one's speaker; each one's frame step; the buckets' members; the
    residual rows of the frames that exist."""
    steps = [frame_step(r, options.max_rate_hz) for r in recs]
    frames = [np.asarray(r.times, float)[::k] for r, k in zip(recs, steps, strict=True)]
    groups = buckets([f.size for f in frames], shape.frames, [len(r.phones) for r in recs])
    names = list(dict.fromkeys(speakers))
    n_spk = max(len(names), shape.speakers)
    fields: dict[str, list[np.ndarray]] = {k: [] for k in Shared._fields if k != "rows"}
    row_index, base = [], 0
    for b, members in enumerate(groups):
        def at_least(sizes: tuple[int, ...], b: int = b) -> int:
            return sizes[b] if b < len(sizes) else 1

        n_max = max([len(recs[i].phones) for i in members] + [at_least(shape.segments)])
        N_max = max([frames[i].size for i in members] + [at_least(shape.frames)])
        R = padded_count(max(len(members), at_least(shape.recordings)), N_max * n_max)
        start, end = np.zeros((R, n_max)), np.zeros((R, n_max))
        ph = np.zeros((R, n_max), np.int64)
        valid = np.zeros((R, n_max), bool)
        times = np.zeros((R, N_max))
        drates = np.zeros(R)
        speaker = np.zeros((R, n_spk))
        for j, i in enumerate(members):
            r, tm = recs[i], frames[i]
            n, N = len(r.phones), tm.size
            # padding segments: far past the last one and from each other, blocking
            # (k_R = 1), so the last real target's forward extent is ~FAR instead of
            # infinite, which changes neither R nor S in float64 (|tau| / FAR underflows)
            far = FAR * np.arange(1, n_max - n + 1)
            start[j] = np.concatenate([[s.start for s in r.phones], far])
            end[j] = np.concatenate([[s.end for s in r.phones], far])
            ph[j, :n] = [ph_index[p] for p in phon_lists[i]]
            valid[j, :n] = True
            times[j] = np.concatenate([tm, np.full(N_max - N, tm[-1] if N else 0.0)])
            rate = metrics.recording_rate(r, preset)
            drates[j] = (0.0 if (rate is None or preset.rate_ref is None)
                         else rate - preset.rate_ref)
            speaker[j, names.index(speakers[i])] = 1.0
            row_index.append(base + j * N_max + np.arange(N))
        for j in range(len(members), R):  # padding recordings: blocking segments far apart
            start[j] = end[j] = FAR * np.arange(1, n_max + 1)
        base += R * N_max
        for k, v in (("times", times), ("start", start), ("end", end), ("ph", ph),
                     ("valid", valid), ("drate", drates), ("speaker", speaker)):
            fields[k].append(v)
    rows = np.concatenate(row_index) if row_index else np.zeros(0, np.int64)
    return Shared(**{k: tuple(v) for k, v in fields.items()}), steps, groups, rows


def observations(recs: Sequence[Any], channels: Sequence[str], steps: Sequence[int],
                  shared: Shared, groups: Sequence[Sequence[int]], messages: list[str]
                  ) -> tuple[tuple[np.ndarray, ...], tuple[np.ndarray, ...],
                             tuple[np.ndarray, ...], np.ndarray]:
    """Per bucket of ``shared`` (its members ``groups``) the (C, R_b, N_b) observations and
    mask and the (C, R_b) rest values; and (C,) the frames with data."""
    C = len(channels)
    obs, mask, rest = [], [], []
    n_data = np.zeros(C)
    for members, times in zip(groups, shared.times, strict=True):
        R, N_max = times.shape
        o, m, rs = np.zeros((C, R, N_max)), np.zeros((C, R, N_max)), np.zeros((C, R))
        for j, i in enumerate(members):
            r, step = recs[i], steps[i]
            for c, ch in enumerate(channels):
                if ch not in r.channels:
                    continue
                y = np.asarray(r.channels[ch], float)[::step]
                ok = ~np.isnan(y)
                o[c, j, : y.size] = np.where(ok, y, 0.0)
                m[c, j, : y.size] = ok
                rs[c, j] = float(r.rest.get(ch, 0.0)) if hasattr(r, "rest") else 0.0
                if not math.isfinite(rs[c, j]):
                    rs[c, j] = 0.0
                    m[c, j] = 0.0
                    messages.append(f"{ch}: the rest value of a recording is not finite; "
                                    "its frames are left out")
                n_data[c] += m[c, j].sum()
        obs.append(o)
        mask.append(m)
        rest.append(rs)
    return tuple(obs), tuple(mask), tuple(rest), n_data
