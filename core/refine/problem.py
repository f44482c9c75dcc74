"""A refinement problem as arrays: the free parameters per channel and the padded data.

:func:`prepare_problem` turns recordings, a seed preset and bounds into a :class:`Problem`:
the free parameters of every fitted channel (:class:`FreeParam`) and two pytrees for the
compiled functions, :class:`Batched` (one row per channel, later per channel x start) and
:class:`Shared` (the recordings' segments and frames, the same for every row).

The recordings are sorted by length into a few buckets (:data:`MAX_BUCKETS`), and within a
bucket padded to the same number of segments and frames (padding segments carry no weight,
padded frames have a zero mask): the compiled functions map over each bucket's recordings
and compile once whatever their number, and a short utterance is not padded to the longest
one's size (the cost of a recording grows with its frames times its segments). The residual
rows are gathered back to the frames that exist, bucket after bucket.
"""

from __future__ import annotations

import dataclasses
import math
from collections.abc import Callable, Mapping, Sequence
from dataclasses import dataclass
from pathlib import Path
from typing import Any, NamedTuple

import numpy as np

from .. import metrics, synthesis
from ..bounds import ParamBound, default_bound, default_trust
from ..labels import REST
from ..options import RefineOptions
from ..params import PARAM_NAMES, PARAM_SPECS
from ..phonemes import LEVELS, tie_key
from ..preset import Preset
from ..recording import MAX_SPEECH_RATE, Recording
from ..recording_refs import unique_name
from ..session import Session
from .params import FreeParam, ParamKey, from_internal, to_internal

BoundsFn = Callable[[str, str, str], ParamBound]
Bounds = Session | BoundsFn | Mapping[tuple[str, str, str], ParamBound] | None

K = len(PARAM_NAMES)
IDX = {n: i for i, n in enumerate(PARAM_NAMES)}

#: spacing (s) of the padding segments past a recording's last one
FAR = 1e300


class Batched(NamedTuple):
    """Arrays with a leading row axis (channel, or channel x start); P = padded vector length.

    ``g0`` (P,) the seed (internal coordinates); ``islog`` (P,) log-scale entries; ``base``
    (K, n_phonemes) the seed's parameter table; ``fidx`` (K, n_phonemes) the vector index of
    each free entry (P = fixed); ``moff`` (K, n_phonemes) each free entry's offset from its
    vector entry, internal coordinates (0 but under ``tie: shift``, where the members of a
    class keep their differences); ``regw`` (P,) the prior's weights, sqrt(lambda) / trust
    half-width; ``wdata`` the data weight 1 / noise sd (1/mm); ``obs``, ``mask``: per bucket
    (R_b, N_b) observations and their mask; ``rest``: per bucket (R_b,); ``adapt``: 1 where
    every speaker gets its own offset (projected out of the residuals), else 0."""

    g0: Any
    islog: Any
    base: Any
    fidx: Any
    moff: Any
    regw: Any
    wdata: Any
    obs: Any
    mask: Any
    rest: Any
    adapt: Any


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


@dataclass
class Problem:
    """A prepared refinement (built by :func:`prepare_problem`).

    ``channels``: the channels actually fitted; ``params[c]``: the free parameters of channel
    c in vector order; ``g0``, ``lo``, ``hi``, ``half`` (C, P): their seeds, boxes and trust
    half-widths in internal coordinates, padded to P; ``messages``: what was left out and why.
    ``noise`` (C,): the noise sd (mm) the data are weighed by (``batched.wdata`` is its
    inverse), set by ``options.noise_mm`` or, ``noise_estimated``, from the residuals.
    ``rows``: which residual rows are frames that exist (the others are padding, zero).
    ``tokens[c]``: the tokens of each phoneme with data on channel c; ``sparse[c]``: for each
    phoneme with fewer than ``options.min_tokens``, where its values come from (the class it
    moves with, or ``"seed"``).
    """

    channels: list[str]
    params: list[list[FreeParam]]
    recordings: list[Any]
    names: list[str]
    phonemes: list[str]
    variant: str
    use_shape: bool
    n_params: int  # padded length P of every channel's vector
    g0: np.ndarray
    x0: np.ndarray
    lo: np.ndarray
    hi: np.ndarray
    half: np.ndarray
    batched: Batched
    shared: Shared
    n_data: np.ndarray  # (C,) frames with data per channel
    messages: list[str]
    rows: np.ndarray = dataclasses.field(default_factory=lambda: np.zeros(0, np.int64))
    noise: np.ndarray = dataclasses.field(default_factory=lambda: np.zeros(0))
    noise_estimated: bool = False
    noise_set: list[bool] = dataclasses.field(default_factory=list)
    tokens: list[dict[str, int]] = dataclasses.field(default_factory=list)
    sparse: list[dict[str, str]] = dataclasses.field(default_factory=list)

    @property
    def keys(self) -> list[list[ParamKey]]:
        """The keys of :attr:`params`, per channel."""
        return [[p.key for p in ps] for ps in self.params]

    @property
    def free(self) -> list[ParamKey]:
        return [p.key for ps in self.params for p in ps]

    @property
    def free_params(self) -> list[FreeParam]:
        return [p for ps in self.params for p in ps]

    @property
    def kinds(self) -> tuple[str, ...]:
        """Parameter names with at least one free entry, in canonical order."""
        names = {k.name for k in self.free}
        return tuple(n for n in PARAM_NAMES if n in names)

    @property
    def shape(self) -> ProblemShape:
        sh = self.shared
        return ProblemShape(tuple(self.phonemes), self.n_params,
                            tuple(t.shape[0] for t in sh.times),
                            tuple(t.shape[1] for t in sh.times),
                            tuple(v.shape[1] for v in sh.start), sh.speaker[0].shape[1])

    @property
    def n_pieces(self) -> int:
        """The recordings (and windows of long ones) fitted, without the padding ones."""
        return int(sum(v.any(axis=1).sum() for v in self.shared.valid))

    def with_noise(self, noise: np.ndarray) -> Problem:
        """This problem with the data weighed under another noise sd per channel (mm)."""
        noise = np.asarray(noise, float)
        return dataclasses.replace(self, noise=noise,
                                   batched=self.batched._replace(wdata=1.0 / noise))


def prepare_problem(recordings: Sequence[Any], preset: Preset, bounds: Bounds,
                    options: RefineOptions, names: Sequence[str] | None = None,
                    anchor: Preset | None = None, shape: ProblemShape | None = None,
                    speakers: Sequence[str] | None = None) -> Problem:
    """Turn recordings, seed and bounds into arrays; ValueError only for bad options.

    ``names``: the recordings' names in results (default: their file names, made unique).
    ``anchor``: the preset the trust box and the regularisation are centred on, when the fit
    goes on from ``preset`` rather than starting at the seed (default: ``preset``).
    ``shape``: pad the arrays to at least this shape (:class:`ProblemShape`), so that
    problems on other recordings (the folds of a cross-validation) compile once.
    ``speakers``: each recording's speaker (default: each recording its own); the
    recordings of one speaker share their offset where offsets are fitted."""
    options.check()
    shape = shape or ProblemShape()
    bound_of = resolve_bounds(bounds)
    messages: list[str] = []
    if speakers is not None and len(speakers) != len(recordings):
        raise ValueError("every recording needs a speaker")
    recs, names, kept = _labelled(recordings, names, messages)
    speaker_of = list(names) if speakers is None else [speakers[i] for i in kept]
    phon_lists = [preset.label_map.map_all([s.label for s in r.phones]) for r in recs]
    inventory = sorted({p for pl in phon_lists for p in pl} | set(shape.inventory))
    channels = _fitted_channels(options.channels, recs, messages)

    rates = [r for r in (metrics.recording_rate(x, preset) for x in recs) if r is not None]
    free_rate = options.rates_fitted(rates) and preset.rate_ref is not None
    n_ph = max(len(inventory), 1)
    base = np.zeros((len(channels), K, n_ph))
    fidx = np.full((len(channels), K, n_ph), -1, dtype=np.int64)
    moff = np.zeros((len(channels), K, n_ph))
    params: list[list[FreeParam]] = []
    tokens = [token_counts(recs, phon_lists, ch) for ch in channels]
    sparse: list[dict[str, str]] = []
    for c, ch in enumerate(channels):
        groups, notes = token_groups(tokens[c], options)
        sparse.append(notes)
        params.append(_channel_params(ch, inventory, set(tokens[c]), groups, preset,
                                      anchor or preset, bound_of, options, base[c], fidx[c],
                                      moff[c], messages, free_rate))
    P = max([len(ps) for ps in params] + [shape.params])
    fidx = np.where(fidx < 0, P, fidx)  # P = "fixed" (one past the vector)
    g0 = _pad([[p.g0 for p in ps] for ps in params], P, 0.0)
    x0 = _pad([[p.x0 for p in ps] for ps in params], P, 0.0)
    lo = _pad([[p.box[0] for p in ps] for ps in params], P, 0.0)
    hi = _pad([[p.box[1] for p in ps] for ps in params], P, 0.0)
    half = _pad([[p.half for p in ps] for ps in params], P, 1.0)
    islog = _pad([[p.log_scale for p in ps] for ps in params], P, 0.0).astype(bool)

    split = [windows(r, metrics.recording_rate(r, preset)) for r in recs]
    pieces = [w for ws in split for w in ws]
    piece_speaker = [spk for ws, spk in zip(split, speaker_of, strict=True) for _ in ws]
    piece_phons = [preset.label_map.map_all([s.label for s in r.phones]) for r in pieces]
    shared, steps, groups, rows = _segments(pieces, piece_phons,
                                            {p: i for i, p in enumerate(inventory)}, preset,
                                            options, shape, piece_speaker)
    obs, mask, rest, n_data = _observations(pieces, channels, steps, shared, groups, messages)
    reg = math.sqrt(options.reg_lambda) / half
    n_free = np.array([[len(ps)] for ps in params] or [[0]])
    reg = np.where(np.arange(P)[None, :] < n_free, reg, 0.0)
    use_shape = bool(
        any(p.name in ("b_bw", "b_fw") for ps in params for p in ps)
        or np.any(base[:, [IDX["b_bw"], IDX["b_fw"]], :] != 0.0)
    )
    adapt = options.offsets_fitted(len(set(speaker_of)))
    given = [options.noise_of(ch) for ch in channels]
    guess = seed_noise(pieces, [ch for ch, v in zip(channels, given, strict=True) if v is None],
                       steps, preset, adapt)
    guesses = iter(guess)
    noise = np.array([next(guesses) if v is None else v for v in given], float)
    batched = Batched(g0=g0, islog=islog, base=base, fidx=fidx, moff=moff, regw=reg,
                      wdata=1.0 / noise, obs=obs, mask=mask, rest=rest,
                      adapt=np.full(len(channels), float(adapt)))
    return Problem(
        channels=channels, params=params, recordings=recs, names=names, phonemes=inventory,
        variant=preset.variant, use_shape=use_shape, n_params=P, g0=g0, x0=x0, lo=lo, hi=hi,
        half=half, batched=batched, shared=shared, n_data=n_data, messages=messages,
        rows=rows, noise=noise, noise_estimated=any(v is None for v in given), tokens=tokens,
        sparse=sparse, noise_set=[v is not None for v in given],
    )


#: the smallest noise sd (mm) a fit assumes: below it, a model that happens to fit nearly
#: exactly would weigh its data without limit against the prior
MIN_NOISE_MM = 1e-3


def seed_noise(pieces: Sequence[Any], channels: Sequence[str], steps: Sequence[int],
               preset: Preset, adapt: bool) -> np.ndarray:
    """(C,) a first noise sd per channel (mm): the RMS of the seed's residuals on the fitted
    frames (after each recording's offset where offsets are fitted). The fit then refines it
    from its own residuals (:func:`core.refine.solve_problem`)."""
    out = np.ones(len(channels))
    for c, ch in enumerate(channels):
        ss, n = 0.0, 0
        for r, step in zip(pieces, steps, strict=True):
            if ch not in r.channels:
                continue
            y = np.asarray(r.channels[ch], float)[::step]
            f = synthesis.trajectory(preset, r.phones, np.asarray(r.times, float)[::step], ch,
                                     speech_rate=metrics.recording_rate(r, preset),
                                     speaker=False)
            d = y - float(r.rest.get(ch, 0.0)) - f
            d = d[np.isfinite(d)]
            if d.size == 0:
                continue
            if adapt:
                d = d - d.mean()
            ss, n = ss + float(d @ d), n + d.size
        if n:
            out[c] = max(math.sqrt(ss / n), MIN_NOISE_MM)
    return out


def token_counts(recs: Sequence[Any], phon_lists: Sequence[Sequence[str]], channel: str
                 ) -> dict[str, int]:
    """How many tokens (segments) of each phoneme have data on ``channel``: at least one
    finite frame inside the segment."""
    out: dict[str, int] = {}
    for r, pl in zip(recs, phon_lists, strict=True):
        y = r.channels.get(channel)
        if y is None:
            continue
        ok = np.isfinite(np.asarray(y, float))
        if not ok.any():
            continue
        times = np.asarray(r.times, float)
        cum = np.concatenate([[0], np.cumsum(ok)])
        starts = np.searchsorted(times, [s.start for s in r.phones], side="left")
        ends = np.searchsorted(times, [s.end for s in r.phones], side="left")
        for ph, a, b in zip(pl, starts, ends, strict=True):
            if cum[b] > cum[a]:
                out[ph] = out.get(ph, 0) + 1
    return out


def token_groups(tokens: Mapping[str, int], options: RefineOptions
                 ) -> tuple[dict[str, tuple[str, bool]], dict[str, str]]:
    """Which phonemes of a channel share values: ``{phoneme: (group, pooled)}`` for every
    phoneme that gets values from the data, and for the sparse ones (fewer tokens than
    ``options.min_tokens`` in their own group) where they went instead.

    A group is the phoneme itself (``tie`` ``"phoneme"``) or its class at ``tie_level``. A
    group with too few tokens is pooled with the other sparse groups of its class one level
    up, and so on up to the most general level (vowels, consonants); ``pooled`` says so
    (its members then move together, keeping the seed's differences). What is still too
    sparse at the top stays at the seed."""
    start = 0 if options.tie == "phoneme" else LEVELS.index(options.tie_level)
    need = options.min_tokens
    groups: dict[str, tuple[str, bool]] = {}
    notes: dict[str, str] = {}
    pending: dict[str, list[str]] = {}
    for ph in sorted(tokens):
        pending.setdefault(_group_key(ph, start), []).append(ph)
    for level in range(start, len(LEVELS)):
        if level > start:
            merged: dict[str, list[str]] = {}
            for members in pending.values():
                for ph in members:
                    merged.setdefault(_group_key(ph, level), []).append(ph)
            pending = merged
        left: dict[str, list[str]] = {}
        for key, members in pending.items():
            if sum(tokens[ph] for ph in members) >= need:
                for ph in members:
                    groups[ph] = (key, level > start)
                    if level > start:
                        notes[ph] = f"with the {_class_words(key)}"
            else:
                left[key] = members
        pending = left
    for members in pending.values():
        for ph in members:
            notes[ph] = "seed"
    return groups, notes


def _group_key(phoneme: str, level: int) -> str:
    return phoneme if level == 0 else f"{LEVELS[level]}:{tie_key(phoneme, level)}"


def _class_words(key: str) -> str:
    """``"broad:labial consonant"`` -> ``"labial consonants"`` (for reports)."""
    name = key.split(":", 1)[-1]
    return name if name.endswith("s") else name + "s"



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


def resolve_bounds(bounds: Bounds) -> BoundsFn:
    """A function ``(phoneme, channel, name) -> ParamBound`` from any accepted form."""
    if bounds is None:
        return default_bound
    if isinstance(bounds, Session):
        return bounds.bound
    if isinstance(bounds, Mapping):
        table = dict(bounds)
        return lambda ph, ch, n: table.get((ph, ch, n)) or default_bound(ph, ch, n)
    if callable(bounds):
        return bounds
    raise TypeError("bounds must be a Session, a mapping or a function (phoneme, channel, name)")


def recording_names(recordings: Sequence[Any]) -> list[str]:
    """File names of the recordings, made unique as a session makes its ids (``-2``, ...)."""
    names: list[str] = []
    for i, r in enumerate(recordings):
        names.append(unique_name(Path(str(r.path)).name or f"recording{i + 1}", names))
    return names


def _labelled(recordings: Sequence[Any], names: Sequence[str] | None, messages: list[str]
              ) -> tuple[list[Any], list[str], list[int]]:
    """The recordings with phone labels, their names, and their indices in ``recordings``."""
    given = recording_names(recordings) if names is None else list(names)
    if len(given) != len(recordings) or len(set(given)) != len(given):
        raise ValueError("every recording needs a name of its own")
    recs, names, kept = [], [], []
    for i, (r, nm) in enumerate(zip(recordings, given, strict=True)):
        if not getattr(r, "phones", None):
            messages.append(f"{nm}: no phone labels; left out of the fit")
            continue
        recs.append(r)
        names.append(nm)
        kept.append(i)
    return recs, names, kept


def _has_data(recording: Any, channel: str) -> bool:
    return (channel in recording.channels
            and bool(np.isfinite(np.asarray(recording.channels[channel], float)).any()))


def _fitted_channels(wanted: Sequence[str], recs: Sequence[Any], messages: list[str]
                     ) -> list[str]:
    channels = []
    for ch in wanted:
        if any(_has_data(r, ch) for r in recs):
            channels.append(ch)
        else:
            messages.append(f"{ch}: no recording has data on this channel; not fitted")
    return channels


def _trust_half(name: str, b: ParamBound, options: RefineOptions) -> float:
    """Trust half-width in internal coordinates."""
    if b.trust is not None:
        t = b.trust
    elif name in options.trust:
        t = options.trust[name]
    else:
        t = default_trust(name, options.trust_scale)
    if PARAM_SPECS[name].log_scale:
        return math.log(max(t, 1.0 + 1e-9))
    return t


def _channel_params(ch: str, inventory: Sequence[str], present: set[str],
                    token_group: Mapping[str, tuple[str, bool]], preset: Preset,
                    anchor: Preset, bound_of: BoundsFn, options: RefineOptions,
                    base: np.ndarray, fidx: np.ndarray, moff: np.ndarray,
                    messages: list[str], free_rate: bool = False) -> list[FreeParam]:
    """The free parameters of one channel, in vector order; fills the channel's table of
    starting values ``base`` (K, n_phonemes), vector indices ``fidx`` (K, n_phonemes) and
    member offsets ``moff`` in place. ``present``: the phonemes with data on the channel;
    ``token_group``: each phoneme with values from the data and its group
    (:func:`token_groups`); the others keep the seed's. With
    ``options.tie == "class"`` the phonemes of one class share a parameter (its seed the mean
    of theirs in internal coordinates), which also sets the preset's other members of that
    class; with ``"shift"`` they move together by one shift (internal coordinates: mm for
    targets, a factor for the rates), keeping their differences, as the sparse phonemes
    pooled into a class do. ``free_rate``: every phoneme's ``T_rate`` is free too."""
    groups: dict[tuple[str, str], list[tuple[int, str]]] = {}  # (group, name) -> members
    pooled: dict[str, bool] = {}
    for j, ph in enumerate(inventory):
        vals = preset.params(ph, ch)
        for name in PARAM_NAMES:
            base[IDX[name], j] = vals[name]
        if ph not in token_group:
            continue
        group, pooled[group] = token_group[ph]
        for name in PARAM_NAMES:
            b = bound_of(ph, ch, name)
            if name == "T_rate" and (preset.rate_ref is None or ph == REST):
                continue
            if not (b.free or (name == "T_rate" and free_rate)):
                continue
            groups.setdefault((group, name), []).append((j, ph))
    out: list[FreeParam] = []
    for (group, name), members in groups.items():
        ph0 = members[0][1]
        b = bound_of(ph0, ch, name)
        names = [ph for _, ph in members]
        shift = options.tie == "shift" or (pooled[group] and options.tie == "phoneme")
        if options.tie != "phoneme" and not pooled[group]:
            # the preset's members of the class not in the data
            start = LEVELS.index(options.tie_level)
            names += [ph for ph in sorted(preset.phonemes) if ph not in names
                      and ph not in present and _group_key(ph, start) == group
                      and bound_of(ph, ch, name).free]
        seeds = [to_internal(name, _inside(anchor.get(ph, ch, name), b, f"{ph}/{ch}/{name}",
                                           messages)) for ph in names[:len(members)]]
        starts = [to_internal(name, min(max(preset.get(ph, ch, name), b.lower), b.upper))
                  for ph in names]
        g = float(np.mean(seeds))
        start = float(np.mean(starts[:len(members)]))
        offsets = [v - start for v in starts] if shift else [0.0] * len(names)
        half = _trust_half(name, b, options)
        box = (max(to_internal(name, b.lower) - min(offsets), g - half),
               min(to_internal(name, b.upper) - max(offsets), g + half))
        if not box[1] > box[0]:
            continue  # nothing to move in
        for (j, _), off in zip(members, offsets, strict=False):
            fidx[IDX[name], j] = len(out)
            moff[IDX[name], j] = off
        out.append(FreeParam(key=ParamKey(ph0, ch, name), seed=from_internal(name, g),
                             lower=b.lower, upper=b.upper, g0=g, box=box, half=half,
                             start=min(max(start, box[0]), box[1]),
                             members=tuple(names) if len(names) > 1 else (),
                             offsets=tuple(offsets) if shift and len(names) > 1 else ()))
    return out


def _inside(value: float, b: ParamBound, where: str, messages: list[str]) -> float:
    """``value`` moved into its bounds (saying so when it was outside)."""
    v = min(max(value, b.lower), b.upper)
    if v != value:
        messages.append(f"{where}: seed {value:g} is outside its bounds "
                        f"[{b.lower:g}, {b.upper:g}]; started from {v:g}")
    return v


def _pad(rows: Sequence[Sequence[float]], P: int, fill: float) -> np.ndarray:
    return np.array([list(r) + [fill] * (P - len(r)) for r in rows], dtype=float).reshape(
        len(rows), P)


def _frame_step(recording: Any, max_rate_hz: float | None) -> int:
    """Every how many frames the fit uses (see ``RefineOptions.max_rate_hz``)."""
    times = np.asarray(recording.times, float)
    if max_rate_hz is None or times.size <= 1:
        return 1
    rate = float(getattr(recording, "rate", 0.0) or 1.0 / np.median(np.diff(times)))
    return max(1, int(math.floor(rate / max_rate_hz + 1e-9)))


#: at most this many buckets of recordings of similar length; a bucket of fewer than
#: :data:`BUCKET_SIZE` recordings is not worth its own compiled loop
MAX_BUCKETS = 4
BUCKET_SIZE = 12


def buckets(frames: Sequence[int], edges: Sequence[int] = ()) -> list[list[int]]:
    """The indices of pieces with ``frames`` frames, sorted into buckets of similar length:
    with ``edges``, each into the first bucket with at least that many frames (the last
    bucket takes the rest); else into equal shares of the pieces sorted by length, as many
    as :data:`MAX_BUCKETS` and :data:`BUCKET_SIZE` allow. Within a bucket the pieces keep
    their order."""
    order = sorted(range(len(frames)), key=lambda i: (frames[i], i))
    if edges:
        out: list[list[int]] = [[] for _ in edges]
        for i in order:
            b = next((k for k, e in enumerate(edges) if frames[i] <= e), len(edges) - 1)
            out[b].append(i)
    else:
        n = max(1, min(MAX_BUCKETS, len(order) // BUCKET_SIZE))
        out = [order[k * len(order) // n:(k + 1) * len(order) // n] for k in range(n)]
    return [sorted(members) for members in out]  # each in the recordings' order


def _segments(recs: Sequence[Any], phon_lists: Sequence[Sequence[str]],
              ph_index: Mapping[str, int], preset: Preset, options: RefineOptions,
              shape: ProblemShape, speakers: Sequence[str]
              ) -> tuple[Shared, list[int], list[list[int]], np.ndarray]:
    """The recordings' segments and (decimated) frames in buckets (:func:`buckets`), each
    padded (to at least ``shape``: the recordings past the real ones have no segments and
    no frames), with each one's speaker; each one's frame step; the buckets' members; the
    residual rows of the frames that exist."""
    steps = [_frame_step(r, options.max_rate_hz) for r in recs]
    frames = [np.asarray(r.times, float)[::k] for r, k in zip(recs, steps, strict=True)]
    groups = buckets([f.size for f in frames], shape.frames)
    names = list(dict.fromkeys(speakers))
    n_spk = max(len(names), shape.speakers)
    fields: dict[str, list[np.ndarray]] = {k: [] for k in Shared._fields if k != "rows"}
    row_index, base = [], 0
    for b, members in enumerate(groups):
        def at_least(sizes: tuple[int, ...], b: int = b) -> int:
            return sizes[b] if b < len(sizes) else 1

        R = max(len(members), at_least(shape.recordings))
        n_max = max([len(recs[i].phones) for i in members] + [at_least(shape.segments)])
        N_max = max([frames[i].size for i in members] + [at_least(shape.frames)])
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


def _observations(recs: Sequence[Any], channels: Sequence[str], steps: Sequence[int],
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
