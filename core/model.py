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

from collections.abc import Mapping
from typing import Any

import numpy as np

from .params import DEFAULT_VARIANT, VARIANTS

Array = Any  # numpy or jax array

#: log-weights below the largest one at an instant by more than this are exactly zero weight
#: in float64 anyway (exp(-745) underflows); used as the "masked" value.
_NEG = -1e300


def _is_jax(xp: Any) -> bool:
    return getattr(xp, "__name__", "").startswith("jax")


def _stop_gradient(xp: Any, x: Array) -> Array:
    if _is_jax(xp):
        import jax

        return jax.lax.stop_gradient(x)
    return x


def safe_pow(xp: Any, x: Array, p: Array) -> Array:
    """``x ** p`` for ``x >= 0``, ``p > 0``, with 0 ** p = 0 and finite gradients at x = 0."""
    pos = x > 0
    safe_x = xp.where(pos, x, 1.0)
    return xp.where(pos, xp.exp(p * xp.log(safe_x)), 0.0)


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
    blocked = k_next >= 1.0
    w = (1.0 - k_next) if variant == "monotone" else k_next
    w = xp.where(blocked, 0.0, w)
    h = _suffix_linear_scan(xp, d, w)
    # h_fw_{n-1} is infinite, so h_fw_i is infinite unless a zero weight (a block, or
    # k_R = 0 under "printed") cuts the chain between i and the end: 0 * inf = 0.
    zeros_from_here = xp.flip(xp.cumsum(xp.flip(w == 0.0, axis=-1), axis=-1), axis=-1)
    h = xp.where(zeros_from_here > 0, h, np.inf)
    return xp.concatenate([h, inf], axis=-1)


def extents(
    t: Array, k_R: Array, variant: str = DEFAULT_VARIANT, xp: Any = np
) -> tuple[Array, Array]:
    """(h_bw, h_fw) of every segment; infinite past the utterance's first/last target.

    ``variant``: ``"monotone"`` (w = 1 - k_R of the neighbour, the default) or ``"printed"``
    (w = k_R of the neighbour, the paper's formula read literally). A neighbour with k_R = 1
    always gives the plain distance between the two targets.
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


def log_weight_terms(
    xp: Any, tau: Array, p: Mapping[str, Array], h_bw: Array, h_fw: Array,
    resistance: bool = True,
) -> tuple[Array, Array]:
    """log(R D) and x = |tau| / h for offsets ``tau`` broadcast against the segment params.

    ``p`` values, ``h_bw`` and ``h_fw`` must broadcast against ``tau``.
    """
    neg = tau < 0
    at = xp.abs(tau)
    q = _side(xp, neg, p["q_bw"], p["q_fw"])
    c = _side(xp, neg, p["c_bw"], p["c_fw"])
    h = _side(xp, neg, h_bw, h_fw)
    log_d = xp.log(p["a"]) - q * safe_pow(xp, at, c)
    x = at / h  # 0 where h is infinite
    if resistance:
        x2 = x * x
        log_d = log_d - 6.0 * x2 * x2
    return log_d, x


def shape_term(xp: Any, tau: Array, x: Array, p: Mapping[str, Array]) -> Array:
    """S = b |tau / h|^p + 1 on the side of tau (1 at tau = 0 and wherever h is infinite)."""
    neg = tau < 0
    b = _side(xp, neg, p["b_bw"], p["b_fw"])
    pe = _side(xp, neg, p["p_bw"], p["p_fw"])
    return 1.0 + b * safe_pow(xp, x, pe)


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
    return t_i, h_bw, h_fw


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
    ex = lambda v: xp.expand_dims(v, -2)  # (..., 1, n)  # noqa: E731
    tau = times[:, None] - ex(t_i)  # (..., N, n)
    pe = {k: ex(v) for k, v in p.items()}
    log_w, x = log_weight_terms(xp, tau, pe, ex(h_bw), ex(h_fw), resistance)
    s = shape_term(xp, tau, x, pe) if shape else 1.0
    return _combine(xp, pe["T"], s, log_w)


def components(
    times: np.ndarray, start: np.ndarray, end: np.ndarray, p: Mapping[str, np.ndarray],
    variant: str = DEFAULT_VARIANT,
) -> dict[str, np.ndarray]:
    """Per-segment curves for drawing (numpy, one channel): each (n, N).

    ``D`` dominance, ``R`` resistance, ``S`` shape, ``RD`` their product, ``t_i``, ``h_bw``,
    ``h_fw`` (n,), and ``F`` the trajectory (N,).
    """
    t_i, h_bw, h_fw = prepare(start, end, p, variant, np)
    tau = times[None, :] - t_i[:, None]
    pc = {k: np.asarray(v)[:, None] for k, v in p.items()}
    with np.errstate(over="ignore", under="ignore"):
        log_d, x = log_weight_terms(np, tau, pc, h_bw[:, None], h_fw[:, None], False)
        x2 = x * x
        log_r = -6.0 * x2 * x2
        s = shape_term(np, tau, x, pc)
        d = np.exp(log_d)
        r = np.exp(log_r)
        f = _combine(np, pc["T"].T, s.T, (log_d + log_r).T)
    return {"D": d, "R": r, "S": s, "RD": r * d, "t_i": t_i, "h_bw": h_bw, "h_fw": h_fw,
            "F": f}


# ---------------------------------------------------------------------------------------
# Fast path (section 5): each instant only sees the targets whose weight is not negligible.
# ---------------------------------------------------------------------------------------

def _negligible_cut(n: int, t_abs_max: float, tol: float = 1e-12) -> float:
    """Log-weight margin below which dropping n terms changes F by less than ``tol`` mm."""
    return float(np.log(max(n, 1)) + np.log(4.0 * (t_abs_max + 1.0)) - np.log(tol))


def evaluate_fast(
    times: np.ndarray, start: np.ndarray, end: np.ndarray, p: Mapping[str, np.ndarray],
    variant: str = DEFAULT_VARIANT, *, chunk: int = 65536,
) -> np.ndarray:
    """Same result as :func:`evaluate` (to ~1e-12 mm), cost linear in the utterance's length.

    Frames are grouped by their nearest target. For each group, a lower bound of the largest
    weight is taken from its own target; a target elsewhere is kept only if an upper bound of
    its weight over the group (its weight at the group's nearest instant: D and R fall
    monotonically away from the target; the shape factor is bounded) comes within the
    negligible margin of it. Blocking phonemes (k_R = 1) make R fall off one target away,
    which is what keeps the groups small. Parameters with leading axes are evaluated per
    leading index. numpy only.
    """
    times = np.asarray(times, dtype=float)
    p = {k: np.asarray(v, dtype=float) for k, v in p.items()}
    lead = np.broadcast_shapes(*(v.shape for v in p.values()))[:-1]
    if lead:
        out = np.empty(lead + times.shape)
        for idx in np.ndindex(*lead):
            sub = {k: np.broadcast_to(v, lead + v.shape[-1:])[idx] for k, v in p.items()}
            out[idx] = evaluate_fast(times, start, end, sub, variant, chunk=chunk)
        return out
    n = np.asarray(start).shape[-1]
    p = {k: np.broadcast_to(v, (n,)) for k, v in p.items()}
    t_i, h_bw, h_fw = prepare(np.asarray(start, float), np.asarray(end, float), p, variant)
    T = p["T"]
    cut = _negligible_cut(n, float(np.max(np.abs(T))))
    with np.errstate(over="ignore", under="ignore", invalid="ignore"):
        return _fast_eval(times, t_i, h_bw, h_fw, p, cut, chunk)


def _upper_log_weight(tau: np.ndarray, p: Mapping[str, np.ndarray], h_bw, h_fw) -> np.ndarray:
    """Upper bound of log(|S| R D) at offsets at least |tau| on tau's side."""
    log_w, x = log_weight_terms(np, tau, p, h_bw, h_fw, True)
    neg = tau < 0
    b_bw, b_fw = np.abs(p["b_bw"]), np.abs(p["b_fw"])
    b = np.where(neg, b_bw, np.where(tau == 0, np.maximum(b_bw, b_fw), b_fw))
    pe = np.where(neg, p["p_bw"], p["p_fw"])
    # sup over x' >= x of |S| R = (1 + |b| x'^p) exp(-6 x'^4) is at most
    # (1 + |b| max(x, 1)^p) exp(-6 x^4): the product falls for x' >= 1 (p <= 8 < 24), and
    # below 1 the shape factor is at most 1 + |b|. D also falls with |tau|.
    s_bound = 1.0 + b * np.maximum(x, 1.0) ** pe
    return log_w + np.log(s_bound)


def _fast_eval(times, t_i, h_bw, h_fw, p, cut, chunk):
    n = t_i.shape[0]
    N = times.shape[0]
    if n == 1:
        return np.full(N, float(p["T"][0]))
    # nearest target of every frame, and the frame range of every group
    mids = 0.5 * (t_i[1:] + t_i[:-1])
    group = np.searchsorted(mids, times, side="right")  # 0..n-1
    counts = np.bincount(group, minlength=n)
    first = np.concatenate([[0], np.cumsum(counts)[:-1]])
    order = np.argsort(group, kind="stable")
    gt = times[order]
    has = counts > 0
    g_lo = np.where(has, gt[np.minimum(first, N - 1)], t_i)
    g_hi = np.where(has, gt[np.minimum(first + counts - 1, N - 1)], t_i)
    # lower bound of the largest log-weight over each group: its own target's weight at the
    # group's edges (the weight is unimodal around its target)
    own = {k: v for k, v in p.items()}
    lw_lo, _ = log_weight_terms(np, g_lo - t_i, own, h_bw, h_fw)
    lw_hi, _ = log_weight_terms(np, g_hi - t_i, own, h_bw, h_fw)
    m_low = np.minimum(lw_lo, lw_hi)
    # a distance beyond which no target can matter (global bound: R <= 1, |S| <= 2,
    # smallest q, and |tau|^c >= min(|tau|^c_min, |tau|^c_max))
    q_min = float(min(p["q_bw"].min(), p["q_fw"].min()))
    c_all = np.concatenate([p["c_bw"], p["c_fw"]])
    c_min, c_max = float(c_all.min()), float(c_all.max())
    budget = np.log(float(p["a"].max())) + np.log(2.0) - (m_low - cut)  # >= q_min g(dist)
    ratio = np.maximum(budget, 0.0) / q_min
    reach = np.where(ratio >= 1.0, ratio ** (1.0 / c_min), ratio ** (1.0 / c_max))
    lo_idx = np.searchsorted(t_i, g_lo - reach, side="left")
    hi_idx = np.searchsorted(t_i, g_hi + reach, side="right")
    # candidate pairs (group k, target j) inside the distance window, then the exact bound
    width = hi_idx - lo_idx
    pk = np.repeat(np.arange(n), width)
    offs = np.arange(pk.size) - np.repeat(np.cumsum(width) - width, width)
    pj = lo_idx[pk] + offs
    tj = t_i[pj]
    near = np.clip(tj, g_lo[pk], g_hi[pk])
    tau = near - tj
    # on the target's own group side, tau = 0 gives the maximum: fine as an upper bound
    pp = {k: v[pj] for k, v in p.items()}
    ub = _upper_log_weight(tau, pp, h_bw[pj], h_fw[pj])
    keep = ub >= m_low[pk] - cut
    keep |= pj == pk
    pk, pj = pk[keep], pj[keep]
    kcount = np.bincount(pk, minlength=n)
    kmax = int(kcount.max())
    table = np.full((n, kmax), -1, dtype=np.int64)
    slot = np.arange(pk.size) - np.repeat(np.cumsum(kcount) - kcount, kcount)
    table[pk, slot] = pj
    out = np.empty(N)
    for s0 in range(0, N, chunk):
        sl = slice(s0, min(N, s0 + chunk))
        idx = table[group[sl]]  # (m, kmax)
        valid = idx >= 0
        j = np.where(valid, idx, 0)
        tau = times[sl, None] - t_i[j]
        pj_ = {k: v[j] for k, v in p.items()}
        log_w, x = log_weight_terms(np, tau, pj_, h_bw[j], h_fw[j])
        log_w = np.where(valid, log_w, _NEG)
        s = shape_term(np, tau, x, pj_)
        out[sl] = _combine(np, pj_["T"], s, log_w)
    return out
