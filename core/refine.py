"""Guarded refinement: hand-tuned values seed a local least-squares fit that cannot run away.

:func:`refine` fits the free parameters of a preset to recordings and returns a
:class:`RefineResult` holding the untouched seed and the proposal; nothing changes until the
caller accepts (keeps ``result.proposal``). It never mutates its inputs and never raises for
numerical trouble: the outcome is in ``result.status``.

The problem
    Residuals ``F(t) + rest - x(t)`` over every recording and chosen channel, NaN samples left
    out, each channel's residuals scaled by ``1 / sqrt(n)`` (so the cost is half the mean
    squared error, mm^2). Parameters are shared by model phoneme (after the label map) across
    recordings. Channels do not share parameters, so each channel is its own problem; all are
    solved together as one batch (and, with several starts, channels x starts).

The guards
    * bounds (the session's, defaults from the SPEC table) and free/fixed flags;
    * a trust box around the seed: each parameter stays within its trust half-width of the
      seed (a factor for the log-scale rates ``q``), see :data:`core.session.DEFAULT_TRUST`;
    * optional regularisation ``reg_lambda``: adds ``lambda * sum(((g - g_seed) / w)^2)`` to
      the cost (``g`` = the parameter, or its log for ``q``; ``w`` = its trust half-width), so
      ``lambda`` is the mean-squared-error price (mm^2) of moving one parameter to the edge of
      its trust box;
    * iteration and time caps, cancellation through a :class:`threading.Event` polled once per
      iteration, and an abort (the seed is kept) when the cost is not finite.

Speed
    Parameters are optimised in internal coordinates (log for ``q``) through a bound transform
    (:mod:`core.solvers`). The Jacobian is exact and cheap: every frame gets its own copy of
    the per-segment parameters and of the target times and extents, so one reverse pass of
    the summed trajectory gives dF(t)/d(segment parameter) for all frames and segments at
    once; ``dt`` and ``k_R``, which act through the target times and extents alone, are
    chained through the small per-recording Jacobian of :func:`core.model.prepare`; a segment
    sum then gathers everything into the free parameters. Recordings are padded to common
    segment and frame counts (padding segments far past the end, blocking and weightless;
    padded frames masked) and mapped over, so the model is compiled once however many
    recordings there are. Compiled functions are cached by problem structure (padded
    segments and frames, number of recordings, of frames, of free parameters, batch size).
"""

from __future__ import annotations

import math
import threading
import time
from collections.abc import Callable, Mapping, Sequence
from dataclasses import asdict, dataclass, field
from pathlib import Path
from typing import Any

import jax
import jax.numpy as jnp
import numpy as np

from . import metrics, model, solvers
from .metrics import ErrorStats
from .params import CHANNELS, PARAM_NAMES, PARAM_SPECS
from .preset import Preset
from .session import (
    DEFAULT_SETTINGS,
    HistoryEntry,
    ParamBound,
    Session,
    default_bound,
    default_trust,
    now_iso,
)

jax.config.update("jax_enable_x64", True)

Key = tuple[str, str, str]  # (phoneme, channel, param)
BoundsFn = Callable[[str, str, str], ParamBound]
STATUSES = solvers.STATUSES

_K = len(PARAM_NAMES)
_IDX = {n: i for i, n in enumerate(PARAM_NAMES)}
_LOG = np.array([PARAM_SPECS[n].log_scale for n in PARAM_NAMES])


@dataclass
class RefineOptions:
    """What to fit and how far the fit may go.

    ``channels``: channels to fit. ``backend``: ``"jaxopt"`` (Levenberg-Marquardt) or
    ``"scipy"`` (trust-region reflective). ``max_iter``: iteration cap (scipy: evaluations).
    ``max_time_s``: wall-time cap (None = none). ``reg_lambda``: pull towards the seed (see the
    module docstring). ``trust``: per-parameter-name default trust half-widths overriding
    :data:`core.session.DEFAULT_TRUST`; ``trust_scale`` multiplies the defaults (log-scale
    ones: raises the factor to that power); a session's per-parameter ``trust`` wins over
    both. ``n_starts``: 1 = the seed only; more adds starts perturbed uniformly within
    ``perturb`` times the trust half-width, drawn with ``random_seed``; the best is kept.
    ``ftol``: relative cost decrease at which an accepted step counts as converged.
    ``corr_threshold``: |r| above which a parameter pair is reported as strongly correlated.
    ``damping``: Levenberg-Marquardt's initial damping, relative to the largest diagonal
    entry of J^T J (jaxopt backend). ``t_first``: first fit the targets alone (the
    trajectory is linear in them, so this stage converges in a few iterations), then
    everything free from there; this keeps the full fit from wandering off while the targets
    are still far off. ``max_rate_hz``: the fit uses every k-th frame of a recording sampled
    faster than this (lip movements have no energy above ~15 Hz, so 100 Hz loses nothing the
    model can follow); the errors before and after are always reported on all frames. None =
    every frame.
    """

    channels: list[str] = field(default_factory=lambda: ["LO"])
    backend: str = "jaxopt"
    max_iter: int = 200
    max_time_s: float | None = 120.0
    reg_lambda: float = 0.0
    trust: dict[str, float] = field(default_factory=dict)
    trust_scale: float = 1.0
    n_starts: int = 1
    random_seed: int = 0
    perturb: float = 0.5
    ftol: float = 1e-9
    corr_threshold: float = 0.9
    t_first: bool = True
    damping: float = 1e-6
    max_rate_hz: float | None = 100.0

    def to_json(self) -> dict[str, Any]:
        return asdict(self)

    @classmethod
    def from_settings(cls, settings: Mapping[str, Any] | None = None,
                      channels: Sequence[str] | None = None, **overrides: Any) -> RefineOptions:
        """Options from a session's ``settings`` (unknown keys ignored), then ``overrides``."""
        known = set(cls.__dataclass_fields__)
        merged = dict(DEFAULT_SETTINGS)
        merged.update(settings or {})
        merged.update({k: v for k, v in overrides.items() if v is not None})
        if channels is not None:
            merged["channels"] = list(channels)
        return cls(**{k: v for k, v in merged.items() if k in known})

    def check(self) -> None:
        """ValueError for options that make no sense (bad backend, negative caps...)."""
        if self.backend not in solvers.BACKENDS:
            raise ValueError(f"unknown backend {self.backend!r} (expected one of "
                             f"{', '.join(solvers.BACKENDS)})")
        bad = [c for c in self.channels if c not in CHANNELS]
        if bad:
            raise ValueError(f"unknown channel {bad[0]!r} (known: {', '.join(CHANNELS)})")
        if not self.channels:
            raise ValueError("no channel to fit")
        if self.max_iter < 1:
            raise ValueError("max_iter must be at least 1")
        if self.max_rate_hz is not None and not self.max_rate_hz > 0:
            raise ValueError("max_rate_hz must be positive (or None for every frame)")
        if self.max_time_s is not None and not self.max_time_s > 0:
            raise ValueError("max_time_s must be positive")
        if not (self.reg_lambda >= 0 and math.isfinite(self.reg_lambda)):
            raise ValueError("reg_lambda must be a finite number >= 0")
        if self.n_starts < 1:
            raise ValueError("n_starts must be at least 1")
        if not self.trust_scale > 0:
            raise ValueError("trust_scale must be positive")
        for n, t in self.trust.items():
            if n not in PARAM_SPECS or not t > 0:
                raise ValueError(f"trust: {n!r} must be a known parameter with a positive width")


@dataclass
class RefineResult:
    """The outcome of :func:`refine`. ``proposal`` is a new preset; ``seed`` a copy of the input.

    ``before`` / ``after``: ``{recording name: {channel: ErrorStats}}`` (mm) for the seed and
    the proposal. ``at_bound``: free parameters that ended on a bound or on the edge of their
    trust box (``bound_side`` says which: "lower", "upper", "trust_lower", "trust_upper").
    ``unmoved``: free parameters that did not change. ``stderr``: standard errors (parameter
    unit) from the Jacobian at the proposal (NaN where not determined). ``correlations``:
    pairs with |r| >= the threshold, strongest first. ``status``: "converged", "max_iter",
    "time", "cancelled", "non_finite" or "failed" (for the last two the proposal equals the
    seed). ``per_channel``: cost and status of each fitted channel.
    """

    seed: Preset
    proposal: Preset
    before: dict[str, dict[str, ErrorStats]]
    after: dict[str, dict[str, ErrorStats]]
    at_bound: list[Key]
    unmoved: list[Key]
    stderr: dict[Key, float]
    correlations: list[tuple[Key, Key, float]]
    n_evals: int
    n_jac: int
    n_iter: int
    elapsed_s: float
    status: str
    message: str
    random_seed: int
    options: RefineOptions
    free: list[Key] = field(default_factory=list)
    bound_side: dict[Key, str] = field(default_factory=dict)
    cost_before: float = math.nan
    cost_after: float = math.nan
    per_channel: dict[str, dict[str, Any]] = field(default_factory=dict)
    backend: str = "jaxopt"

    @property
    def ok(self) -> bool:
        """True if the proposal is a usable fit (converged, or stopped by a cap or cancel)."""
        return self.status in ("converged", "max_iter", "time", "cancelled")

    def history_entry(self, accepted: bool | None = None) -> HistoryEntry:
        """This result as a session history entry (not yet decided unless ``accepted``)."""
        def errs(d):
            return {r: {c: e.to_json() for c, e in chs.items()} for r, chs in d.items()}

        opts = self.options.to_json()
        opts["n_evals"] = self.n_evals
        opts["elapsed_s"] = round(self.elapsed_s, 3)
        return HistoryEntry(
            id="", time=now_iso(), channels=list(self.options.channels), options=opts,
            seed=self.seed.to_json(), proposal=self.proposal.to_json(),
            before=errs(self.before), after=errs(self.after), accepted=accepted,
            status=self.status, message=self.message, random_seed=self.random_seed,
        )


# ---------------------------------------------------------------------------------------------
# Problem set-up (numpy)
# ---------------------------------------------------------------------------------------------

@dataclass
class Problem:
    """A prepared refinement (built by :func:`prepare_problem`; opaque to callers).

    ``channels``: the channels actually fitted; ``keys[c]``: the free parameters of channel c
    in vector order; ``messages``: what was left out and why.
    """

    channels: list[str]
    keys: list[list[Key]]
    recordings: list[Any]
    names: list[str]
    phonemes: list[str]
    variant: str
    use_shape: bool
    n_params: int  # padded length P of every channel's vector
    g0: np.ndarray  # (C, P) seed, internal coordinates
    lo: np.ndarray  # (C, P) box
    hi: np.ndarray
    half: np.ndarray  # (C, P) trust half-widths (internal coordinates)
    batched: dict[str, Any]
    shared: dict[str, Any]
    n_data: np.ndarray  # (C,) frames with data per channel
    messages: list[str]
    bound_info: dict[Key, tuple[float, float, float, float]]  # lower, upper, trust lo, hi

    @property
    def free(self) -> list[Key]:
        return [k for ks in self.keys for k in ks]

    @property
    def kinds(self) -> tuple[str, ...]:
        """Parameter names with at least one free entry, in canonical order."""
        names = {k[2] for k in self.free}
        return tuple(n for n in PARAM_NAMES if n in names)


def _rec_names(recordings: Sequence[Any]) -> list[str]:
    names: list[str] = []
    for i, r in enumerate(recordings):
        base = Path(str(getattr(r, "path", f"recording{i + 1}"))).name or f"recording{i + 1}"
        name, k = base, 2
        while name in names:
            name, k = f"{base}#{k}", k + 1
        names.append(name)
    return names


def _resolve_bounds(bounds: Session | BoundsFn | Mapping[Key, ParamBound] | None) -> BoundsFn:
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


def _to_internal(name: str, v: float) -> float:
    return math.log(v) if PARAM_SPECS[name].log_scale else v


def _trust_half(name: str, b: ParamBound, options: RefineOptions) -> float:
    """Trust half-width in internal coordinates."""
    spec = PARAM_SPECS[name]
    if b.trust is not None:
        t = b.trust
    elif name in options.trust:
        t = options.trust[name]
    else:
        t = default_trust(name, options.trust_scale)
    if spec.log_scale:
        return math.log(max(t, 1.0 + 1e-9))
    return t


def prepare_problem(
    recordings: Sequence[Any], preset: Preset,
    bounds: Session | BoundsFn | Mapping[Key, ParamBound] | None,
    options: RefineOptions,
) -> Problem:
    """Turn recordings, seed and bounds into arrays; ValueError only for bad options."""
    options.check()
    bound_of = _resolve_bounds(bounds)
    messages: list[str] = []
    names_all = _rec_names(recordings)
    recs, names = [], []
    for r, nm in zip(recordings, names_all, strict=True):
        if not getattr(r, "phones", None):
            messages.append(f"{nm}: no phone labels; left out of the fit")
            continue
        recs.append(r)
        names.append(nm)
    lm = preset.label_map
    phon_lists = [lm.map_all([s.label for s in r.phones]) for r in recs]
    inventory = sorted({p for pl in phon_lists for p in pl})
    ph_index = {p: i for i, p in enumerate(inventory)}

    # which channels have data where
    channels: list[str] = []
    for ch in options.channels:
        has = [
            ch in r.channels and np.isfinite(np.asarray(r.channels[ch], float)).any()
            for r in recs
        ]
        if any(has):
            channels.append(ch)
        else:
            messages.append(f"{ch}: no recording has data on this channel; not fitted")

    # free parameters per channel
    keys: list[list[Key]] = []
    infos: dict[Key, tuple[float, float, float, float]] = {}
    g0s, los, his, halves, logs = [], [], [], [], []
    base = np.zeros((len(channels), _K, max(len(inventory), 1)))
    fidx_list = []
    for c, ch in enumerate(channels):
        present = set()
        for r, pl in zip(recs, phon_lists, strict=True):
            if ch in r.channels and np.isfinite(np.asarray(r.channels[ch], float)).any():
                present.update(pl)
        kc: list[Key] = []
        g0c, loc, hic, halfc, logc = [], [], [], [], []
        fidx = np.full((_K, max(len(inventory), 1)), -1, dtype=np.int64)
        for ph in inventory:
            vals = preset.params(ph, ch)
            for name in PARAM_NAMES:
                base[c, _IDX[name], ph_index[ph]] = vals[name]
            if ph not in present:
                continue
            for name in PARAM_NAMES:
                b = bound_of(ph, ch, name)
                if not b.free:
                    continue
                if name == "T_rate" and preset.rate_ref is None:
                    continue
                lo_i, hi_i = _to_internal(name, b.lower), _to_internal(name, b.upper)
                seed = min(max(vals[name], b.lower), b.upper)
                if seed != vals[name]:
                    messages.append(f"{ph}/{ch}/{name}: seed {vals[name]:g} is outside its "
                                    f"bounds [{b.lower:g}, {b.upper:g}]; started from {seed:g}")
                g = _to_internal(name, seed)
                half = _trust_half(name, b, options)
                tlo, thi = max(lo_i, g - half), min(hi_i, g + half)
                if not thi > tlo:
                    continue  # nothing to move in
                fidx[_IDX[name], ph_index[ph]] = len(kc)
                kc.append((ph, ch, name))
                g0c.append(g)
                loc.append(tlo)
                hic.append(thi)
                halfc.append(half)
                logc.append(PARAM_SPECS[name].log_scale)
                infos[(ph, ch, name)] = (
                    b.lower, b.upper,
                    math.exp(tlo) if PARAM_SPECS[name].log_scale else tlo,
                    math.exp(thi) if PARAM_SPECS[name].log_scale else thi,
                )
        keys.append(kc)
        g0s.append(g0c)
        los.append(loc)
        his.append(hic)
        halves.append(halfc)
        logs.append(logc)
        fidx_list.append(fidx)
    P = max([len(k) for k in keys] + [1])

    def pad(rows, fill):
        return np.array([list(r) + [fill] * (P - len(r)) for r in rows], dtype=float).reshape(
            len(rows), P)

    g0 = pad(g0s, 0.0)
    lo = pad(los, 0.0)
    hi = pad(his, 0.0)
    half = pad(halves, 1.0)
    islog = pad(logs, 0.0).astype(bool)
    fidx_all = np.stack(fidx_list) if fidx_list else np.zeros((0, _K, 1), np.int64)
    fidx_all = np.where(fidx_all < 0, P, fidx_all)  # P = "fixed" (one past the vector)

    # data: every recording padded to the same number of segments and frames (padding
    # segments carry no weight, padded frames have a zero mask), so the jax functions map over
    # recordings and compile once whatever their number; the residual rows are then gathered
    # back to the frames that exist, recording after recording
    seg_l, frame_l = [], []
    for r, pl in zip(recs, phon_lists, strict=True):
        times_all = np.asarray(r.times, float)
        step = 1
        if options.max_rate_hz is not None and times_all.size > 1:
            rate = float(getattr(r, "rate", 0.0) or 1.0 / np.median(np.diff(times_all)))
            step = max(1, int(math.floor(rate / options.max_rate_hz + 1e-9)))
        frame_l.append((times_all[::step], step))
        rate = metrics.recording_rate(r, preset)
        drate = 0.0 if (rate is None or preset.rate_ref is None) else rate - preset.rate_ref
        seg_l.append((np.asarray([s.start for s in r.phones], float),
                      np.asarray([s.end for s in r.phones], float),
                      np.asarray([ph_index[p] for p in pl], np.int64), float(drate)))
    R = len(recs)
    n_max = max([s[0].size for s in seg_l] + [1])
    N_max = max([f[0].size for f in frame_l] + [1])
    start = np.zeros((R, n_max))
    end = np.zeros((R, n_max))
    ph = np.zeros((R, n_max), np.int64)
    valid = np.zeros((R, n_max), bool)
    times = np.zeros((R, N_max))
    drates = np.zeros(R)
    row_index = []
    for i, ((st, en, pi, dr), (tm, _)) in enumerate(zip(seg_l, frame_l, strict=True)):
        n, N = st.size, tm.size
        # padding segments: far past the last one and from each other, blocking (k_R = 1),
        # so the last real target's forward extent is ~_FAR instead of infinite, which
        # changes neither R nor S in float64 (|tau| / _FAR underflows)
        far = _FAR * np.arange(1, n_max - n + 1)
        start[i] = np.concatenate([st, far])
        end[i] = np.concatenate([en, far])
        ph[i, :n] = pi
        valid[i, :n] = True
        times[i] = np.concatenate([tm, np.full(N_max - N, tm[-1] if N else 0.0)])
        drates[i] = dr
        row_index.append(i * N_max + np.arange(N))
    row_index = np.concatenate(row_index) if row_index else np.zeros(0, np.int64)
    obs = np.zeros((len(channels), R, N_max))
    mask = np.zeros((len(channels), R, N_max))
    rest = np.zeros((len(channels), R))
    n_data = np.zeros(len(channels))
    for i, (r, (tm, step)) in enumerate(zip(recs, frame_l, strict=True)):
        for c, ch in enumerate(channels):
            if ch not in r.channels:
                continue
            y = np.asarray(r.channels[ch], float)[::step]
            ok = ~np.isnan(y)
            obs[c, i, : tm.size] = np.where(ok, y, 0.0)
            mask[c, i, : tm.size] = ok
            rest[c, i] = float(r.rest.get(ch, 0.0)) if hasattr(r, "rest") else 0.0
            if not math.isfinite(rest[c, i]):
                rest[c, i] = 0.0
                mask[c, i] = 0.0
                messages.append(f"{ch}: the rest value of a recording is not finite; "
                                "its frames are left out")
            n_data[c] += mask[c, i].sum()
    wdata = 1.0 / np.sqrt(np.maximum(n_data, 1.0))
    reg = math.sqrt(options.reg_lambda) / half
    reg = np.where(np.arange(P)[None, :] < np.array([[len(k)] for k in keys] or [[0]]), reg, 0.0)
    use_shape = bool(
        any(n in ("b_bw", "b_fw") for ks in keys for (_, _, n) in ks)
        or np.any(base[:, [_IDX["b_bw"], _IDX["b_fw"]], :] != 0.0)
    )
    batched = {
        "g0": g0, "islog": islog, "base": base, "fidx": fidx_all, "regw": reg,
        "wdata": wdata,
        "obs": obs, "mask": mask, "rest": rest,
    }
    shared = {"times": times, "start": start, "end": end, "ph": ph, "valid": valid,
              "drate": drates, "rows": row_index}
    return Problem(
        channels=channels, keys=keys, recordings=list(recs), names=names, phonemes=inventory,
        variant=preset.variant, use_shape=use_shape, n_params=P, g0=g0, lo=lo, hi=hi,
        half=half, batched=batched, shared=shared, n_data=n_data,
        messages=messages, bound_info=infos,
    )


# ---------------------------------------------------------------------------------------------
# Residuals and Jacobian (jax)
# ---------------------------------------------------------------------------------------------

def _table(g, b):
    """The (K, n_phonemes) parameter table of one channel, free entries from ``g``."""
    x = jnp.where(b["islog"], jnp.exp(g), g)
    xpad = jnp.concatenate([x, jnp.zeros((1,), x.dtype)])
    fidx = b["fidx"]
    return jnp.where(fidx < x.shape[0], xpad[jnp.minimum(fidx, x.shape[0])], b["base"]), x


def _seg_params(seg, drate):
    p = {n: seg[i] for i, n in enumerate(PARAM_NAMES)}
    p["T"] = model.rate_adjusted_targets(p["T"], p["T_rate"], drate)
    return p


#: spacing (s) of the padding segments past a recording's last one
_FAR = 1e300
#: the parameters of a padding segment: the defaults, blocking
_PAD = np.array([1.0 if n == "k_R" else PARAM_SPECS[n].default for n in PARAM_NAMES])
#: the parameters that act through the target times and extents (model.prepare) alone
_PREPARED = ("dt", "k_R")


def _rows_eval(times, start, end, p, variant, use_shape, pre=None):
    """F(t) where frame t has its own copy of the segment parameters (arrays (N, n)).

    ``pre``: (t_i, h_bw, h_fw), each (N, n) or (n,), when they are given rather than computed
    from the rows."""
    t_i, h_bw, h_fw = model.prepare(start, end, p, variant, jnp) if pre is None else pre
    tau = times[:, None] - t_i
    log_w, x = model.log_weight_terms(jnp, tau, p, h_bw, h_fw, True)
    s = model.shape_term(jnp, tau, x, p) if use_shape else 1.0
    return model._combine(jnp, p["T"], s, log_w)


def _rec_segments(table, ph, valid):
    """(K, n) parameters of one recording's segments (padding segments get :data:`_PAD`)."""
    seg = table[:, ph]
    return jnp.where(valid[None, :], seg, jnp.asarray(_PAD)[:, None])


def _make_fns(variant: str, use_shape: bool, kinds: tuple[str, ...]):
    """Residual and Jacobian for one channel; ``kinds``: the parameter names with a free
    entry (the Jacobian differentiates only those).

    Both map over the (padded) recordings, so the model appears once in the compiled graph.
    The Jacobian differentiates the per-frame copies of the parameters that enter the weights
    directly, and the per-frame copies of the target times and extents; the parameters that
    act through those alone (``dt``, ``k_R``) are then chained through the small per-recording
    Jacobian of :func:`core.model.prepare` (one forward pass per parameter), instead of
    recomputing the extents for every frame."""
    kind_idx = np.array([_IDX[n] for n in kinds], dtype=np.int64)
    direct = [i for i in kind_idx if PARAM_NAMES[i] not in _PREPARED]
    via_pre = [i for i in kind_idx if PARAM_NAMES[i] in _PREPARED]

    def residual(g, b, s):
        table, _ = _table(g, b)

        def one(times, start, end, ph, valid, drate):
            p = _seg_params(_rec_segments(table, ph, valid), drate)
            return model.evaluate(times, start, end, p, variant, shape=use_shape, xp=jnp)

        f = jax.vmap(one)(s["times"], s["start"], s["end"], s["ph"], s["valid"], s["drate"])
        r = b["mask"] * (f + b["rest"][:, None] - b["obs"]) * b["wdata"]
        return jnp.concatenate([r.reshape(-1)[s["rows"]], b["regw"] * (g - b["g0"])])

    def jacobian(g, b, s):
        table, x = _table(g, b)
        P = g.shape[0]
        dx_dg = jnp.where(b["islog"], x, 1.0)

        def one(times, start, end, ph, valid, drate, mask):
            N, n = times.shape[0], ph.shape[0]
            seg = _rec_segments(table, ph, valid)  # (K, n)
            p = _seg_params(seg, drate)
            pre = model.prepare(start, end, p, variant, jnp)

            def f_rows(sp, pr):
                full = [jnp.broadcast_to(seg[i][None, :], (N, n)) for i in range(_K)]
                for j, i in enumerate(direct):
                    full[int(i)] = sp[j]
                return _rows_eval(times, start, end, _seg_params(full, drate), variant,
                                  use_shape, pr)

            spread = jnp.broadcast_to(seg[np.array(direct, np.int64)][:, None, :],
                                      (len(direct), N, n))
            ones = jnp.ones((N,), g.dtype)
            grads = {}
            if via_pre:
                pre_rows = tuple(jnp.broadcast_to(v[None, :], (N, n)) for v in pre)
                _, vjp = jax.vjp(f_rows, spread, pre_rows)
                G, G_pre = vjp(ones)  # (k, N, n) and 3 x (N, n)
                for i in via_pre:
                    name = PARAM_NAMES[i]

                    def prep(v, name=name):
                        return model.prepare(start, end, {**p, name: v}, variant, jnp)

                    M = jax.jacfwd(prep)(p[name])  # 3 x (n, n): d(t_i, h_bw, h_fw) / d v_j
                    grads[int(i)] = sum(
                        jnp.where(jnp.isfinite(gp), gp, 0.0) @ jnp.where(jnp.isfinite(m), m, 0.0)
                        for gp, m in zip(G_pre, M, strict=True))
            else:
                _, vjp = jax.vjp(lambda sp: f_rows(sp, pre), spread)
                (G,) = vjp(ones)
            for j, i in enumerate(direct):
                grads[int(i)] = G[j]
            Gk = jnp.stack([grads[int(i)] for i in kind_idx])  # (k, N, n): dF_t / d(segment)
            # sum the per-segment derivatives into the free parameters (index P = fixed;
            # padding segments are fixed)
            sel = jnp.where(valid[None, :], b["fidx"][kind_idx][:, ph], P).reshape(-1)
            cols = jnp.transpose(Gk, (0, 2, 1)).reshape(-1, N)  # (k * n, N)
            Jx = jax.ops.segment_sum(cols, sel, num_segments=P + 1)[:P].T  # (N, P)
            return (mask * b["wdata"])[:, None] * Jx * dx_dg[None, :]

        J = jax.vmap(one)(s["times"], s["start"], s["end"], s["ph"], s["valid"], s["drate"],
                          b["mask"])
        return jnp.concatenate([J.reshape(-1, P)[s["rows"]], jnp.diag(b["regw"])], axis=0)

    return residual, jacobian


_FNS: dict[tuple, tuple[Any, Any]] = {}
_FNS_LOCK = threading.Lock()


def problem_functions(variant: str, use_shape: bool, kinds: tuple[str, ...] = PARAM_NAMES
                      ) -> tuple[Any, Any]:
    """The (residual, jacobian) functions for a model variant and set of free parameter
    names (cached, so each problem structure compiles once)."""
    key = (variant, use_shape, tuple(kinds))
    with _FNS_LOCK:
        if key not in _FNS:
            _FNS[key] = _make_fns(variant, use_shape, tuple(kinds))
        return _FNS[key]


def _tile(tree: Any, reps: int) -> Any:
    return jax.tree.map(lambda a: np.repeat(np.asarray(a), reps, axis=0), tree)


def _batch(problem: Problem, n_starts: int) -> Any:
    return jax.tree.map(jnp.asarray, _tile(problem.batched, n_starts))


def _shared(problem: Problem) -> Any:
    return jax.tree.map(jnp.asarray, problem.shared)


def warmup(problem: Problem, options: RefineOptions | None = None) -> None:
    """Compile the solver for this problem's structure (one iteration, result discarded), so
    that a later :func:`refine` of the same structure starts at once. Safe off the main
    thread."""
    options = options or RefineOptions(channels=problem.channels)
    if not problem.channels:
        return
    res, jac = problem_functions(problem.variant, problem.use_shape, problem.kinds)
    S = max(1, options.n_starts)
    solvers.solve_least_squares(
        res, np.repeat(problem.g0, S, 0), np.repeat(problem.lo, S, 0),
        np.repeat(problem.hi, S, 0), jac_fn=jac, batched=_batch(problem, S),
        shared=_shared(problem), backend=options.backend, max_iter=1,
    )


# ---------------------------------------------------------------------------------------------
# The refinement
# ---------------------------------------------------------------------------------------------

#: the targets-first stage stops once an accepted step gains less than this (relative): it
#: only places the targets for the full fit, whose first iterations move them again. Measured
#: on the demo session: 1e-6 saves ~10 iterations of a plateau at the stage's end against
#: options.ftol, at the same or lower final costs except one channel (LLP, +0.2%); 1e-4
#: ended LLO at a higher cost. Levenberg-Marquardt only: scipy's TRF ended the HPRC bench
#: fit at a higher cost with it.
_STAGE1_FTOL = 1e-6


def _starts(problem: Problem, options: RefineOptions) -> np.ndarray:
    """(C * S, P) starting points: the seed, then perturbed seeds inside the box."""
    C, P = problem.g0.shape
    S = options.n_starts
    out = np.repeat(problem.g0, S, axis=0).reshape(C, S, P)
    if S > 1:
        rng = np.random.default_rng(options.random_seed)
        u = rng.uniform(-1.0, 1.0, size=(C, S - 1, P))
        pert = problem.g0[:, None, :] + u * options.perturb * problem.half[:, None, :]
        out[:, 1:, :] = np.clip(pert, problem.lo[:, None, :], problem.hi[:, None, :])
    return out.reshape(C * S, P)


def _errors(preset: Preset, problem_recs: Sequence[Any], names: Sequence[str],
            channels: Sequence[str]) -> dict[str, dict[str, ErrorStats]]:
    out = {}
    for r, nm in zip(problem_recs, names, strict=True):
        chs = [c for c in channels if c in r.channels]
        out[nm] = metrics.recording_errors(preset, r, chs)
    return out


def _stats(problem: Problem, sol: solvers.LSQSolution, rows: np.ndarray, g_best: np.ndarray,
           at_bound: set[Key], threshold: float
           ) -> tuple[dict[Key, float], list[tuple[Key, Key, float]]]:
    """Standard errors and strong correlations from the data Jacobian at the proposal.

    ``rows``: the batch row of each channel's best start. cov = s^2 (J^T J)^-1 over the free
    parameters not on a bound, s^2 = SSR / (n - p); J in mm per parameter unit.
    """
    stderr: dict[Key, float] = {}
    corr: list[tuple[Key, Key, float]] = []
    jac, res = sol.extra.get("jac"), sol.extra.get("residual")
    if jac is None or res is None:
        return stderr, corr
    for c, keys in enumerate(problem.keys):
        if not keys:
            continue
        for k in keys:
            stderr[k] = math.nan
        w = float(problem.batched["wdata"][c])
        n_rows = jac.shape[1] - problem.n_params
        J = jac[rows[c], :n_rows, : len(keys)] / w  # mm per internal unit
        r = res[rows[c], :n_rows] / w
        g = g_best[c, : len(keys)]
        islog = problem.batched["islog"][c, : len(keys)]
        J = J / np.where(islog, np.exp(g), 1.0)[None, :]  # mm per parameter unit
        use = [i for i, k in enumerate(keys)
               if k not in at_bound and np.all(np.isfinite(J[:, i])) and np.any(J[:, i] != 0)]
        dof = int(problem.n_data[c]) - len(use)
        if not use or dof <= 0:
            continue
        s2 = float(r @ r) / dof
        A = J[:, use]
        try:
            cov = s2 * np.linalg.pinv(A.T @ A, rcond=1e-12, hermitian=True)
        except np.linalg.LinAlgError:
            continue
        d = np.sqrt(np.clip(np.diag(cov), 0.0, None))
        for j, i in enumerate(use):
            stderr[keys[i]] = float(d[j]) if d[j] > 0 else math.nan
        with np.errstate(invalid="ignore", divide="ignore"):
            R = cov / np.outer(d, d)
        for a in range(len(use)):
            for bb in range(a + 1, len(use)):
                v = R[a, bb]
                if math.isfinite(v) and abs(v) >= threshold:
                    corr.append((keys[use[a]], keys[use[bb]], float(v)))
    corr.sort(key=lambda t: -abs(t[2]))
    return stderr, corr


def refine(
    recordings: Sequence[Any],
    preset: Preset,
    bounds: Session | BoundsFn | Mapping[Key, ParamBound] | None,
    options: RefineOptions | None = None,
    progress: Callable[[dict[str, Any]], Any] | None = None,
    cancel: threading.Event | None = None,
    problem: Problem | None = None,
) -> RefineResult:
    """Refine ``preset``'s free parameters on ``recordings``; returns seed and proposal.

    ``bounds``: a :class:`Session` (its :meth:`Session.bound`), a function
    ``(phoneme, channel, name) -> ParamBound``, a mapping of explicit bounds, or None for the
    defaults. ``progress`` is called from the calling thread about once per iteration with a
    dict (``iteration``, ``cost``, ``best_cost``, ``n_evals``, ``elapsed_s``, ``backend``).
    ``cancel``: set it from another thread to stop at the next iteration (status
    "cancelled"; the proposal is the best point so far). ``problem``: a
    :func:`prepare_problem` result for these same arguments, to skip the set-up.

    Raises ValueError only for invalid ``options``; numerical trouble is in the status.
    """
    t0 = time.perf_counter()
    options = options or RefineOptions()
    seed = preset.copy()
    if problem is None:
        problem = prepare_problem(recordings, seed, bounds, options)
    channels = problem.channels
    before = _errors(seed, problem.recordings, problem.names, options.channels)
    free = problem.free

    def finish(proposal: Preset, status: str, message: str, sol=None, g_best=None,
               per_channel=None, rows=None) -> RefineResult:
        after = _errors(proposal, problem.recordings, problem.names, options.channels)
        unmoved, at_bound, side = [], [], {}
        stderr: dict[Key, float] = {}
        corr: list = []
        for k in free:
            v0, v1 = seed.get(*k), proposal.get(*k)
            lo, hi, tlo, thi = problem.bound_info[k]
            tol = 1e-6 * max(thi - tlo, 1e-12)
            if abs(v1 - v0) <= tol:
                unmoved.append(k)
            if status in ("non_finite", "failed"):
                continue
            for name, edge in (("lower", lo), ("upper", hi), ("trust_lower", tlo),
                               ("trust_upper", thi)):
                if abs(v1 - edge) <= tol and k not in side:
                    if name.startswith("trust") and abs(edge - (lo if "lower" in name
                                                                 else hi)) <= tol:
                        continue
                    side[k] = name
                    at_bound.append(k)
        if g_best is not None and status not in ("non_finite", "failed"):
            try:
                stderr, corr = _stats(problem, sol, rows, g_best, set(at_bound),
                                      options.corr_threshold)
            except Exception:  # noqa: BLE001 - statistics are optional, never fatal
                stderr, corr = {}, []
        msg = message
        if problem.messages:
            msg = message + " (" + "; ".join(problem.messages) + ")"
        return RefineResult(
            seed=seed, proposal=proposal, before=before, after=after, at_bound=at_bound,
            unmoved=unmoved, stderr=stderr, correlations=corr,
            n_evals=int(sol.n_evals.sum()) if sol is not None else 0,
            n_jac=int(sol.n_jac.sum()) if sol is not None else 0,
            n_iter=int(sol.n_iter.max()) if sol is not None and sol.n_iter.size else 0,
            elapsed_s=time.perf_counter() - t0, status=status, message=msg,
            random_seed=options.random_seed, options=options, free=list(free),
            bound_side=side,
            cost_before=float(np.sum(sol.cost0[:: options.n_starts])) if sol is not None
            else math.nan,
            cost_after=float(sum(pc["cost"] for pc in (per_channel or {}).values()))
            if per_channel else math.nan,
            per_channel=per_channel or {}, backend=options.backend,
        )

    if not channels or not free:
        why = "nothing to fit: no free parameter on a channel with data"
        return finish(seed.copy(), "failed", why)
    if cancel is not None and cancel.is_set():
        return finish(seed.copy(), "cancelled", "cancelled before it started")

    res_fn, jac_fn = problem_functions(problem.variant, problem.use_shape, problem.kinds)
    S = options.n_starts
    x0 = _starts(problem, options)
    lo = np.repeat(problem.lo, S, axis=0)
    hi = np.repeat(problem.hi, S, axis=0)
    remaining = None
    if options.max_time_s is not None:
        remaining = max(options.max_time_s - (time.perf_counter() - t0), 1e-3)
    batched, shared = _batch(problem, S), _shared(problem)
    is_T = np.array([[k[2] == "T" for k in ks] + [False] * (problem.n_params - len(ks))
                     for ks in problem.keys])
    is_T = np.repeat(is_T, S, axis=0)
    stage1 = None
    try:
        if options.t_first and is_T.any() and not is_T[np.isfinite(lo)].all():
            # stage 1: the targets alone (same shapes: the others get an empty box)
            lo1, hi1 = np.where(is_T, lo, x0), np.where(is_T, hi, x0)
            stage1 = solvers.solve_least_squares(
                res_fn, x0, lo1, hi1, jac_fn=jac_fn, batched=batched, shared=shared,
                backend=options.backend, max_iter=min(options.max_iter, 20),
                max_time_s=remaining, cancel=cancel, progress=progress,
                ftol=max(options.ftol, _STAGE1_FTOL) if options.backend == "jaxopt"
                else options.ftol, damping=options.damping,
            )
            if stage1.status in ("non_finite", "failed"):
                return finish(seed.copy(), stage1.status, stage1.message, stage1)
            if stage1.status in ("cancelled", "time"):
                sol = stage1
            else:
                x0 = np.clip(stage1.x, lo, hi)
                if remaining is not None:
                    remaining = max(options.max_time_s - (time.perf_counter() - t0), 1e-3)
        if stage1 is None or stage1.status not in ("cancelled", "time"):
            sol = solvers.solve_least_squares(
                res_fn, x0, lo, hi, jac_fn=jac_fn, batched=batched, shared=shared,
                backend=options.backend, max_iter=options.max_iter, max_time_s=remaining,
                ftol=options.ftol, cancel=cancel, progress=progress, damping=options.damping,
            )
            if stage1 is not None:
                sol.n_evals = sol.n_evals + stage1.n_evals
                sol.n_jac = sol.n_jac + stage1.n_jac
                sol.n_iter = sol.n_iter + stage1.n_iter
                sol.cost0 = stage1.cost0
    except Exception as exc:  # noqa: BLE001 - the caller gets a status, not a traceback
        return finish(seed.copy(), "failed", f"the solver failed: {exc}")
    if sol.status in ("non_finite", "failed"):
        return finish(seed.copy(), sol.status, sol.message, sol)

    C, P = problem.g0.shape
    cost = sol.cost.reshape(C, S)
    best = np.nanargmin(np.where(np.isfinite(cost), cost, np.inf), axis=1)
    xs = sol.x.reshape(C, S, P)
    g_best = xs[np.arange(C), best]
    proposal = seed.copy()
    per_channel: dict[str, dict[str, Any]] = {}
    for c, ch in enumerate(channels):
        for j, k in enumerate(problem.keys[c]):
            g = float(g_best[c, j])
            name = k[2]
            v = math.exp(g) if PARAM_SPECS[name].log_scale else g
            lo_b, hi_b, tlo, thi = problem.bound_info[k]
            v = min(max(v, tlo), thi)
            if abs(v - seed.get(*k)) <= 1e-6 * max(thi - tlo, 1e-12):
                v = seed.get(*k)  # did not move: keep the seed's exact value
                g_best[c, j] = _to_internal(name, v)
            proposal.set(*k, v)
        st = sol.statuses[c * S + int(best[c])]
        per_channel[ch] = {
            "cost": float(cost[c, best[c]]), "cost_seed": float(sol.cost0[c * S]),
            "status": st, "best_start": int(best[c]), "n_free": len(problem.keys[c]),
            "start_costs": [float(v) for v in cost[c]],
        }
    n_free = len(free)
    message = (f"{sol.message}; {n_free} free parameters on {', '.join(channels)}, "
               f"{len(problem.recordings)} recording(s)")
    if S > 1:
        message += f", best of {S} starts (random seed {options.random_seed})"
    proposal.provenance = dict(proposal.provenance)
    proposal.provenance["refined"] = {"time": now_iso(), "status": sol.status,
                                      "channels": list(channels), "backend": options.backend}
    rows = np.arange(C) * S + best
    return finish(proposal, sol.status, message, sol, g_best, per_channel, rows)


__all__ = [
    "STATUSES", "Problem", "RefineOptions", "RefineResult", "prepare_problem",
    "problem_functions", "refine", "warmup",
]
