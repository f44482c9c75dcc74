"""A refinement problem as arrays: the free parameters per channel and the padded data.

:func:`prepare_problem` turns recordings, a seed preset and bounds into a :class:`Problem`:
the free parameters of every fitted channel (:class:`FreeParam`) and two pytrees for the
compiled functions, :class:`Batched` (one row per channel, later per channel x start) and
:class:`Shared` (the recordings' segments and frames, the same for every row).

How the recordings become padded arrays (windows, buckets of similar length) is
:mod:`.frames`; which phonemes share values when some have too few tokens, :mod:`.tokens`.
The data are weighed by a noise sd per channel (:func:`seed_noise` gives a first one), the
prior by sqrt(lambda) over each parameter's trust half-width.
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
from ..options import RefineOptions
from ..params import PARAM_NAMES, PARAM_SPECS
from ..phonemes import LEVELS
from ..preset import Preset
from ..recording import is_rest
from ..recording_refs import unique_name
from ..session import Session
from .frames import ProblemShape, Shared, observations, segments, windows
from .params import FreeParam, ParamKey, from_internal, to_internal
from .tokens import group_key, token_counts, token_groups

BoundsFn = Callable[[str, str, str], ParamBound]
Bounds = Session | BoundsFn | Mapping[tuple[str, str, str], ParamBound] | None

K = len(PARAM_NAMES)
IDX = {n: i for i, n in enumerate(PARAM_NAMES)}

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
    phon_lists = [preset.names_of([s.label for s in r.phones]) for r in recs]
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
        groups, notes = token_groups(tokens[c], options, preset.model_phoneme)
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
    piece_phons = [preset.names_of([s.label for s in r.phones]) for r in pieces]
    shared, steps, groups, rows = segments(pieces, piece_phons,
                                           {p: i for i, p in enumerate(inventory)}, preset,
                                           options, shape, piece_speaker)
    obs, mask, rest, n_data = observations(pieces, channels, steps, shared, groups, messages)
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
            if name == "T_rate" and (preset.rate_ref is None
                                     or is_rest(ph, preset.label_map)):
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
                      and ph not in present
                      and group_key(ph, start, preset.model_phoneme) == group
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


