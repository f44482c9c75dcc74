"""The modified Cohen-Massaro model of Cosi et al. (2002): the one implementation.

Every function takes an array namespace ``xp`` (``numpy`` for drawing and the command line,
``jax.numpy`` for fitting under ``jit``/``grad``/``vmap``), so numpy and jax evaluate the very
same formulas. Parameters are mappings ``name -> array`` of shape ``(..., n)``: one value per
segment (leading axes are free, e.g. channels). Times are in seconds, amplitudes in mm.

Equations (SPEC section 1), with tau = t - t_i:

* dominance (3):  D = a exp(-q_bw |tau|^c_bw) for tau <= 0, a exp(-q_fw |tau|^c_fw) for tau > 0
* resistance (4): R = exp(-6 |tau / h_bw|^4) for tau < 0,  exp(-6 |tau / h_fw|^4) for tau > 0
* shape (5):      S = b_bw |tau / h_bw|^p_bw + 1,          b_fw |tau / h_fw|^p_fw + 1
* trajectory (6): F = sum T S R D / sum R D

Weights ``R D`` are handled as logarithms and normalised by their largest value at each
instant, so F stays finite when every weight underflows far from all targets.
"""

from __future__ import annotations

import os
from collections.abc import Mapping
from concurrent.futures import ThreadPoolExecutor
from typing import Any

import numpy as np

from .params import DEFAULT_VARIANT, VARIANTS

Array = Any  # numpy or jax array

#: the smallest temporal extent (s); coinciding targets would otherwise give h = 0
H_MIN = 1e-6

_TINY = 1e-300

#: a weight w below this cuts the chain of extents from the infinite one past the
#: utterance's end (the extents before it are finite). The fit's solvers keep a bounded
#: parameter a millionth of its range inside its bounds, so a blocking k_R of 1 is 1 - 10^-6
#: to them: under "monotone" its weight 10^-6 must still cut the chain (the extents then
#: differ from the block's by a millionth, and the fit can unblock it smoothly), not make
#: every extent before it infinite; under "printed", where w = k_R, a k_R that close to 1
#: blocks as 1 does.
BLOCK_TOL = 1e-5


def _is_jax(xp: Any) -> bool:
    return getattr(xp, "__name__", "").startswith("jax")


def _stop_gradient(xp: Any, x: Array) -> Array:
    if _is_jax(xp):
        import jax

        return jax.lax.stop_gradient(x)
    return x


def safe_pow(xp: Any, x: Array, p: Array) -> Array:
    """``x ** p`` for ``x >= 0``, ``p > 0``, with 0 ** p = 0 and finite gradients at x = 0."""
    if xp is np:  # no gradients here: exp(p log 0) = exp(-inf) = 0 already
        with np.errstate(divide="ignore", invalid="ignore"):
            return np.exp(p * np.log(x))
    pos = x > 0
    safe_x = xp.where(pos, x, 1.0)
    return xp.where(pos, xp.exp(p * xp.log(safe_x)), 0.0)


def rate_adjusted_targets(T: Array, T_rate: Array, drate: Array | float) -> Array:
    """Targets at a speech rate ``drate`` away from the preset's reference rate (section 5):
    T + T_rate * (rate - rate_ref). T_rate = 0 (the default) means "not at all"."""
    return T + T_rate * drate


def target_times(start: Array, end: Array, dt: Array, xp: Any = np) -> Array:
    """t_i = (start + end) / 2 + dt, kept inside the segment [start, end]."""
    return xp.clip(0.5 * (start + end) + dt, start, end)


def _suffix_linear_scan(xp: Any, d: Array, w: Array) -> Array:
    """Solve h_i = d_i + w_i h_{i+1} (h past the end = 0) along the last axis.

    Hillis-Steele doubling: log2(n) vectorised steps, the same code under numpy and jax,
    differentiable, no Python loop over segments.
    """
    a, b = d, w
    n = d.shape[-1]
    s = 1
    while s < n:
        pad = xp.zeros(d.shape[:-1] + (s,), dtype=d.dtype)
        a_next = xp.concatenate([a[..., s:], pad], axis=-1)
        b_next = xp.concatenate([b[..., s:], pad], axis=-1)
        a = a + b * a_next
        b = b * b_next
        s *= 2
    return a


def _forward_extents(xp: Any, t: Array, k_R: Array, variant: str) -> Array:
    """h_fw_i from the recursion of section 3.2, computed from the utterance's end."""
    n = t.shape[-1]
    inf = xp.full(t.shape[:-1] + (1,), np.inf, dtype=t.dtype)
    if n == 1:
        return inf
    d = t[..., 1:] - t[..., :-1]  # t_{i+1} - t_i, i = 0..n-2
    k_next = k_R[..., 1:]
    if variant == "monotone":
        w = 1.0 - k_next  # continuous in k_R up to the block at 1 (w = 0)
    else:
        w = xp.where(k_next >= 1.0 - BLOCK_TOL, 0.0, k_next)
    # a subnormal weight counts as zero: XLA flushes subnormals to zero, numpy does not
    w = xp.where(w < _TINY, 0.0, w)
    h = _suffix_linear_scan(xp, d, w)
    # h_fw_{n-1} is infinite, so h_fw_i is infinite unless a (near) zero weight (a block, or
    # k_R = 0 under "printed") cuts the chain between i and the end: 0 * inf = 0.
    cuts = xp.flip(xp.cumsum(xp.flip(w < BLOCK_TOL, axis=-1), axis=-1), axis=-1)
    h = xp.where(cuts > 0, h, np.inf)
    return xp.concatenate([h, inf], axis=-1)


def extents(
    t: Array, k_R: Array, variant: str = DEFAULT_VARIANT, xp: Any = np
) -> tuple[Array, Array]:
    """(h_bw, h_fw) of every segment; infinite past the utterance's first/last target.

    ``variant``: ``"monotone"`` (w = 1 - k_R of the neighbour, the default) or ``"printed"``
    (w = k_R of the neighbour, the paper's formula read literally). A neighbour with k_R = 1
    always gives the plain distance between the two targets (:data:`BLOCK_TOL`: and one
    a millionth below 1, under "monotone" that distance and a millionth of the next extent).
    """
    if variant not in VARIANTS:
        raise ValueError(f"unknown model variant {variant!r} (expected one of {VARIANTS})")
    h_fw = _forward_extents(xp, t, k_R, variant)
    # backward = forward on the time-reversed utterance
    h_bw = xp.flip(
        _forward_extents(xp, -xp.flip(t, axis=-1), xp.flip(k_R, axis=-1), variant), axis=-1
    )
    return h_bw, h_fw


def _side(xp: Any, neg: Array, bw: Array, fw: Array) -> Array:
    return xp.where(neg, bw, fw)


def sided_log_weight(
    xp: Any, at: Array, log_a: Array, q: Array, c: Array, h: Array, resistance: bool = True
) -> tuple[Array, Array]:
    """log(R D) = log a - q |tau|^c - 6 |tau/h|^4 and x = |tau| / h, for one side's values.

    ``at`` = |tau|. An infinite extent ``h`` gives x = 0, so R = 1 and S = 1.
    """
    log_w = log_a - q * safe_pow(xp, at, c)
    x = at / h
    if resistance:
        x2 = x * x
        log_w = log_w - 6.0 * x2 * x2
    return log_w, x


def sided_shape(xp: Any, x: Array, b: Array, pe: Array) -> Array:
    """S = b x^p + 1 for one side's values (x = |tau| / h)."""
    return 1.0 + b * safe_pow(xp, x, pe)


def log_weight_terms(
    xp: Any, tau: Array, p: Mapping[str, Array], h_bw: Array, h_fw: Array,
    resistance: bool = True,
) -> tuple[Array, Array]:
    """log(R D) and x = |tau| / h for offsets ``tau`` broadcast against the segment params.

    ``p`` values, ``h_bw`` and ``h_fw`` must broadcast against ``tau``.
    """
    neg = tau < 0
    return sided_log_weight(
        xp, xp.abs(tau), xp.log(p["a"]), _side(xp, neg, p["q_bw"], p["q_fw"]),
        _side(xp, neg, p["c_bw"], p["c_fw"]), _side(xp, neg, h_bw, h_fw), resistance,
    )


def shape_term(xp: Any, tau: Array, x: Array, p: Mapping[str, Array]) -> Array:
    """S = b |tau / h|^p + 1 on the side of tau (1 at tau = 0 and wherever h is infinite)."""
    neg = tau < 0
    return sided_shape(xp, x, _side(xp, neg, p["b_bw"], p["b_fw"]),
                       _side(xp, neg, p["p_bw"], p["p_fw"]))


def _combine(xp: Any, target: Array, shape: Array, log_w: Array) -> Array:
    """sum T S w / sum w along the last axis, with weights normalised by their maximum."""
    m = _stop_gradient(xp, xp.max(log_w, axis=-1, keepdims=True))
    w = xp.exp(log_w - m)
    return xp.sum(target * shape * w, axis=-1) / xp.sum(w, axis=-1)


def prepare(
    start: Array, end: Array, p: Mapping[str, Array], variant: str = DEFAULT_VARIANT,
    xp: Any = np,
) -> tuple[Array, Array, Array]:
    """Target times and extents: (t_i, h_bw, h_fw), each shaped like the parameters."""
    t_i = target_times(start, end, p["dt"], xp)
    h_bw, h_fw = extents(t_i, p["k_R"] * xp.ones_like(t_i), variant, xp)
    # two targets at the same instant would give a zero extent (0/0 in R and S)
    return t_i, xp.maximum(h_bw, H_MIN), xp.maximum(h_fw, H_MIN)


def evaluate(
    times: Array, start: Array, end: Array, p: Mapping[str, Array],
    variant: str = DEFAULT_VARIANT, *, resistance: bool = True, shape: bool = True,
    xp: Any = np,
) -> Array:
    """The trajectory F(t) (eq. 6; eq. 2 with ``resistance=shape=False``), dense formula.

    ``times``: (N,) seconds. ``start``/``end``: (n,) segment edges. ``p``: parameter arrays of
    shape (..., n), already including any speech-rate change of ``T``. Returns (..., N).
    Segments must be in time order and not overlap.
    """
    t_i, h_bw, h_fw = prepare(start, end, p, variant, xp)
    return evaluate_prepared(times, t_i, h_bw, h_fw, p, resistance=resistance, shape=shape,
                             xp=xp)


def evaluate_prepared(
    times: Array, t_i: Array, h_bw: Array, h_fw: Array, p: Mapping[str, Array], *,
    resistance: bool = True, shape: bool = True, xp: Any = np,
) -> Array:
    """F(t) of :func:`evaluate` from the target times and extents of :func:`prepare`, which
    do not depend on ``times``: a window of frames may be given the targets near it with
    the extents of the whole utterance, and derivatives in ``times`` are those of F."""
    ex = lambda v: xp.expand_dims(v, -2)  # (..., 1, n)  # noqa: E731
    tau = times[:, None] - ex(t_i)  # (..., N, n)
    pe = {k: ex(v) for k, v in p.items()}
    log_w, x = log_weight_terms(xp, tau, pe, ex(h_bw), ex(h_fw), resistance)
    s = shape_term(xp, tau, x, pe) if shape else 1.0
    return _combine(xp, pe["T"], s, log_w)


def components(
    times: np.ndarray, start: np.ndarray, end: np.ndarray, p: Mapping[str, np.ndarray],
    variant: str = DEFAULT_VARIANT, previous: Mapping[str, np.ndarray] | None = None,
    overwrite: bool = False,
) -> dict[str, np.ndarray]:
    """Per-segment curves for drawing (numpy): each (..., n, N) for parameters (..., n)
    (leading axes: channels, computed together).

    ``D`` dominance, ``R`` resistance, ``S`` shape, ``RD`` their product, ``t_i``, ``h_bw``,
    ``h_fw`` (..., n), and ``F`` the trajectory (..., N); ``log_w`` (log R D) and ``inputs``
    (each segment's target time, extents and parameters) serve ``previous``.

    ``previous``: an earlier result at the same ``times``: a segment whose target time,
    extents and parameters are those it had there keeps its curves from it (a moved
    boundary changes two or three segments of a recording), only F is summed again.
    ``overwrite``: ``previous``'s arrays may be written over and returned (its caller keeps
    only the new result), rather than copied.
    """
    t_i, h_bw, h_fw = prepare(start, end, p, variant, np)
    names = sorted(p)
    inputs = np.stack([t_i, h_bw, h_fw, *(np.broadcast_to(p[k], t_i.shape) for k in names)])
    rows = np.ones(t_i.shape, dtype=bool)  # the segments to compute
    if previous is not None and previous["inputs"].shape == inputs.shape and \
            np.array_equal(previous["times"], times):
        rows = np.any(previous["inputs"] != inputs, axis=0)
    at = np.nonzero(rows)
    tau = times - t_i[at][:, None]
    pc = {k: np.broadcast_to(p[k], t_i.shape)[at][:, None] for k in names}
    with np.errstate(over="ignore", under="ignore"):
        log_d, x = log_weight_terms(np, tau, pc, h_bw[at][:, None], h_fw[at][:, None], False)
        x2 = x * x
        log_r = -6.0 * x2 * x2
        new = {"S": shape_term(np, tau, x, pc), "D": np.exp(log_d), "R": np.exp(log_r),
               "log_w": log_d + log_r}
        new["RD"] = new["R"] * new["D"]
        out: dict[str, np.ndarray] = {}
        for k, v in new.items():
            if rows.all():
                out[k] = v.reshape(t_i.shape + times.shape)
            else:
                out[k] = previous[k] if overwrite else previous[k].copy()
                out[k][at] = v
        swap = lambda a: np.swapaxes(a, -1, -2)  # (..., N, n): _combine sums the targets  # noqa: E731
        T = np.broadcast_to(p["T"], t_i.shape)[..., None]
        f = _combine(np, swap(T), swap(out["S"]), swap(out["log_w"]))
    out.update({"t_i": t_i, "h_bw": h_bw, "h_fw": h_fw, "F": f, "inputs": inputs,
                "times": times})
    return out


# ---------------------------------------------------------------------------------------
# Fast path (section 5): each instant only sees the targets whose weight is not negligible.
# ---------------------------------------------------------------------------------------

def _negligible_cut(n: int, t_abs_max: float, tol: float) -> float:
    """Log-weight margin below which dropping n terms changes F by less than ``tol`` mm.

    A dropped term has |S| R D at most exp(-cut) times the largest weight; n of them move the
    weighted mean by at most 3 n exp(-cut) (max |T| + 1).
    """
    return float(np.log(max(n, 1)) + np.log(4.0 * (t_abs_max + 1.0)) - np.log(tol))


def evaluate_fast(
    times: np.ndarray, start: np.ndarray, end: np.ndarray, p: Mapping[str, np.ndarray],
    variant: str = DEFAULT_VARIANT, *, tol: float = 1e-11, threads: int | None = None,
) -> np.ndarray:
    """:func:`evaluate` (eq. 6) within ``tol`` mm, at a cost linear in the utterance's length.

    Frames are grouped into half-cells: the frames nearest to target k on one side of it. For
    each group a lower bound of the largest weight comes from its own target (its weight at
    the group's far edge). A target is kept for the group only if an upper bound of its
    weight there (its weight at the group's nearest instant: D and R fall monotonically away
    from a target, and |S| R is bounded) comes within the negligible margin of that. Blocking
    phonemes (k_R = 1) make R vanish about one target away, which keeps the groups small.
    Leading parameter axes (channels) are evaluated in parallel threads. numpy only.
    """
    times = np.asarray(times, dtype=float)
    start = np.asarray(start, dtype=float)
    end = np.asarray(end, dtype=float)
    if times.size > 1 and np.any(np.diff(times) < 0):
        order = np.argsort(times, kind="stable")
        out = evaluate_fast(times[order], start, end, p, variant, tol=tol, threads=threads)
        res = np.empty_like(out)
        res[..., order] = out
        return res
    p = {k: np.asarray(v, dtype=float) for k, v in p.items()}
    n = start.shape[-1]
    lead = np.broadcast_shapes(*(v.shape for v in p.values()))[:-1]
    pb = {k: np.broadcast_to(v, lead + (n,)) for k, v in p.items()}
    out = np.empty(lead + times.shape)
    jobs = list(np.ndindex(*lead)) if lead else [()]

    def one(idx: tuple) -> None:
        sub = {k: v[idx] for k, v in pb.items()}
        with np.errstate(over="ignore", under="ignore", invalid="ignore", divide="ignore"):
            out[idx] = _fast_one(times, start, end, sub, variant, tol)

    workers = min(len(jobs), threads or os.cpu_count() or 1)
    if workers > 1:
        with ThreadPoolExecutor(workers) as pool:
            list(pool.map(one, jobs))
    else:
        for idx in jobs:
            one(idx)
    return out


def _fast_one(times, start, end, p, variant, tol) -> np.ndarray:
    n = start.shape[0]
    N = times.shape[0]
    t_i, h_bw, h_fw = prepare(start, end, p, variant)
    if n == 1:
        return np.full(N, float(p["T"][0]))
    if N == 0:
        return np.empty(0)
    cut = _negligible_cut(n, float(np.max(np.abs(p["T"]))), tol)
    log_a = np.log(p["a"])
    # half-cells: group 2k = [mid_{k-1}, t_k) (backward side of k), 2k+1 = [t_k, mid_k)
    mids = 0.5 * (t_i[1:] + t_i[:-1])
    bounds = np.empty(2 * n - 1)
    bounds[0::2] = t_i
    bounds[1::2] = mids
    edges = np.concatenate([[0], np.searchsorted(times, bounds, side="left"), [N]])
    g_first, g_count = edges[:-1], np.diff(edges)
    n_groups = 2 * n
    owner = np.arange(n_groups) // 2
    fw_group = (np.arange(n_groups) % 2) == 1
    has = g_count > 0
    lo_t = np.where(has, times[np.minimum(g_first, N - 1)], t_i[owner])
    hi_t = np.where(has, times[np.minimum(g_first + g_count - 1, N - 1)], t_i[owner])
    # lower bound of the largest log-weight in each group: its own target at the far edge
    far = np.where(fw_group, hi_t, lo_t)
    at_far = np.abs(far - t_i[owner])
    sq = {s: np.where(fw_group, p[f"{s}_fw"][owner], p[f"{s}_bw"][owner]) for s in ("q", "c")}
    h_own = np.where(fw_group, h_fw[owner], h_bw[owner])
    m_low, _ = sided_log_weight(np, at_far, log_a[owner], sq["q"], sq["c"], h_own)
    # candidate pairs (group g, target j): each target with the groups within its reach
    # (see _reach), each pair with its side fixed: targets before the group see it
    # forwards, targets after it backwards; screened in blocks small enough to stay in cache
    table = _sided_table(p, t_i, log_a, h_bw, h_fw)  # (8, 2n): backward, then forward
    floor = m_low - cut

    def screen(pg: np.ndarray, pj: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        own = pj == owner[pg]
        col = pj + n * np.where(own, fw_group[pg], pj < owner[pg])
        t_j, la_j, q_j, c_j, h_j, b_j, pe_j = np.take(table[:7], col, axis=1)
        at = np.abs(np.clip(t_j, lo_t[pg], hi_t[pg]) - t_j)
        ub, x = sided_log_weight(np, at, la_j, q_j, c_j, h_j)
        # sup over x' >= x of |S| R is at most (1 + |b| max(x, 1)^p) exp(-6 x^4): the
        # product falls for x' >= 1 (p <= 8 < 24), and below 1 the shape factor is at most
        # 1 + |b|
        if b_j.any():
            ub = ub + np.log1p(np.abs(b_j) * np.maximum(x, 1.0) ** pe_j)
        keep = (ub >= floor[pg]) | own
        return pg[keep], col[keep]

    kept = [screen(pg, pj) for pg, pj in _candidates(t_i, p, log_a, h_bw, h_fw, cut, lo_t,
                                                      hi_t, _level_of(m_low), has)]
    pg = np.concatenate([k[0] for k in kept])
    # by group, and within a group by target (the order the candidates came in)
    order = np.argsort(pg, kind="stable")
    pg = pg[order]
    sided = np.take(table, np.concatenate([k[1] for k in kept])[order], axis=1)
    kcount = np.bincount(pg, minlength=n_groups)
    slot_start = np.cumsum(kcount) - kcount
    out = np.empty(N)
    # groups with the same number of kept targets and of frames are evaluated together as
    # one (groups, frames, targets) block, the targets' values broadcast over the frames,
    # in chunks small enough to stay in cache
    gs_all = np.flatnonzero(has)
    key = kcount[gs_all] * (N + 1) + g_count[gs_all]
    order = np.argsort(key, kind="stable")
    keys, starts = np.unique(key[order], return_index=True)
    ends = np.append(starts[1:], order.size)
    for kv, a0, a1 in zip(keys, starts, ends, strict=True):
        k, c = int(kv // (N + 1)), int(kv % (N + 1))
        gs = gs_all[order[a0:a1]]
        step = max(1, _CHUNK_PAIRS // (k * c))
        for b0 in range(0, gs.size, step):
            g = gs[b0:b0 + step]
            v = np.take(sided, slot_start[g][:, None] + np.arange(k),
                        axis=1)[:, :, None, :]  # (8, G, 1, k)
            f = g_first[g][:, None] + np.arange(c)  # (G, c)
            at = np.abs(np.take(times, f)[:, :, None] - v[0])
            log_w, x = sided_log_weight(np, at, v[1], v[2], v[3], v[4])
            s = sided_shape(np, x, v[5], v[6]) if v[5].any() else 1.0
            out[f] = _combine(np, v[7], s, log_w)
    return out


#: pairs evaluated at once by the fast path (a few hundred kB of float64 per array)
_CHUNK_PAIRS = 65536


#: log-weight floors at which per-target reaches are tabulated (0, -1, -3, -7, ...)
_LEVELS = -(2.0 ** np.arange(16) - 1.0)


def _level_of(m_low: np.ndarray) -> np.ndarray:
    """Index of the highest tabulated floor at or below each group's lower bound."""
    idx = np.searchsorted(-_LEVELS, -m_low, side="left")
    return np.minimum(idx, _LEVELS.size)  # == size: below every floor, reach everything


def _reach(log_a, q, c, h, cut: float, floor: float) -> np.ndarray:
    """Distance beyond which a target's |S| R D is below exp(floor - cut) on one side.

    D alone gives it (R <= 1 and |S| R <= 2), and so does R alone with D <= a: for
    x = |tau|/h >= 1, |S| R <= 2 x^8 exp(-6 x^4) <= 2 exp(-4 x^4). The smaller one holds.
    """
    budget = np.maximum(log_a + np.log(2.0) + cut - floor, 0.0)
    by_d = (budget / q) ** (1.0 / c)
    by_r = h * np.maximum((budget / 4.0) ** 0.25, 1.0)
    return np.minimum(by_d, by_r)


def _candidates(t_i, p, log_a, h_bw, h_fw, cut, lo_t, hi_t, level, has):
    """Blocks of candidate pairs ``(groups, targets)``: for every target the frame groups
    within its reach on each side (:func:`_reach` at the group's tabulated floor), and its
    own two groups; a superset of the pairs whose weight is not negligible. A target's groups
    are consecutive (groups are in time order), so each target gives one run of them; the
    pairs come target by target, each target's groups in order."""
    n = t_i.shape[0]
    j_all = np.arange(n)
    for lev in np.flatnonzero(np.bincount(level[has])):
        sel = np.flatnonzero(has & (level == lev))
        if lev >= _LEVELS.size:  # below every floor: every target
            yield np.tile(sel, n), np.repeat(j_all, sel.size)
            continue
        floor = float(_LEVELS[lev])
        # a target after a group is seen backwards from the group's last frame, one before
        # it forwards from its first; groups 2j and 2j + 1 are its own
        r_bw = _reach(log_a, p["q_bw"], p["c_bw"], h_bw, cut, floor)
        r_fw = _reach(log_a, p["q_fw"], p["c_fw"], h_fw, cut, floor)
        first = np.minimum(np.searchsorted(hi_t[sel], t_i - r_bw, side="left"),
                           np.searchsorted(sel, 2 * j_all, side="left"))
        last = np.maximum(np.searchsorted(lo_t[sel], t_i + r_fw, side="right"),
                          np.searchsorted(sel, 2 * j_all + 2, side="left"))
        count = last - first
        total = np.cumsum(count)
        cuts = np.searchsorted(total, np.arange(_CHUNK_PAIRS, total[-1], _CHUNK_PAIRS))
        blocks = np.unique(np.concatenate([[0], cuts, [n]]))
        for j0, j1 in zip(blocks[:-1], blocks[1:], strict=True):
            c = count[j0:j1]
            pj = np.repeat(j_all[j0:j1], c)
            pos = np.arange(pj.size) + np.repeat(first[j0:j1] - (np.cumsum(c) - c), c)
            yield sel[pos], pj


def _sided_table(p, t_i, log_a, h_bw, h_fw) -> np.ndarray:
    """Per target and side, the values a frame needs: columns 0..n-1 backward, n..2n-1
    forward; rows t_i, log a, q, c, h, b, p, T."""
    def side(name, h):
        return np.stack([t_i, log_a, p[f"q_{name}"], p[f"c_{name}"], h, p[f"b_{name}"],
                         p[f"p_{name}"], p["T"]])

    return np.concatenate([side("bw", h_bw), side("fw", h_fw)], axis=1)
