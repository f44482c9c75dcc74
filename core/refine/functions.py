"""The residuals and the exact Jacobian of a refinement problem (jax), compiled once per
problem structure.

Residuals ``F(t) + rest - x(t)`` over every recording, NaN samples and padded frames masked
(zero rows), over the noise sd, then the prior's rows. The Jacobian is exact and cheap: every frame
gets its own copy of the per-segment parameters and of the target times and extents, so one
reverse pass of the summed trajectory gives dF(t)/d(segment parameter) for all frames and
segments at once; ``dt`` and ``k_R``, which act through the target times and extents alone,
are chained through the small per-recording Jacobian of :func:`core.model.prepare`; a
segment sum then gathers everything into the free parameters.

The solvers get both in square-root form (:func:`solver_functions`, :mod:`.normal`): per
recording, the residuals and their Jacobian rows are made and at once added into the sums a
Gauss-Newton step needs, so no array of the corpus's frames is held;
:func:`problem_functions` keeps the per-frame rows, against which the tests check them.
"""

from __future__ import annotations

import threading
from collections.abc import Callable
from typing import Any

import jax
import jax.numpy as jnp
import numpy as np

from .. import model
from ..params import PARAM_NAMES, PARAM_SPECS
from ..solvers import Joint
from . import normal
from .frames import at_once
from .problem import IDX, Batched, K, Problem, Shared

jax.config.update("jax_enable_x64", True)

ResidualFn = Callable[[Any, Batched, Shared], Any]


#: (K, 1) which rows of a parameter table are on a log scale (their internal coordinate is
#: the log)
_LOG_ROWS = np.array([[PARAM_SPECS[n].log_scale] for n in PARAM_NAMES])


def _table(g, b):
    """The (K, n_phonemes) parameter table of one channel, free entries from ``g`` (each
    entry its vector entry plus its member offset, in internal coordinates), and the
    derivative of each entry with respect to its vector entry."""
    P = g.shape[0]
    gpad = jnp.concatenate([g, jnp.zeros((1,), g.dtype)])
    ge = gpad[jnp.minimum(b.fidx, P)] + b.moff
    val = jnp.where(_LOG_ROWS, jnp.exp(ge), ge)
    free = b.fidx < P
    return jnp.where(free, val, b.base), jnp.where(_LOG_ROWS, val, 1.0)


def _seg_params(seg, drate):
    p = {n: seg[i] for i, n in enumerate(PARAM_NAMES)}
    p["T"] = model.rate_adjusted_targets(p["T"], p["T_rate"], drate)
    return p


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


def _over_recordings(fn, *args):
    """``fn`` mapped over the leading (recording) axis of ``args``: all at once (vmap) for a
    few recordings, in groups of :func:`~.frames.at_once` for many or long ones (the buckets
    are padded to a multiple of it, so that the model is compiled once, with no second copy
    for a remainder)."""
    (R, N), n = args[0].shape, args[1].shape[1]  # times (R, N), start (R, n)
    b = at_once(R, N * n)
    if b == R:
        return jax.vmap(fn)(*args)
    return jax.lax.map(lambda a: fn(*a), args, batch_size=b)


def _project(xs, b, s):
    """Residuals (R_b, N_b) or Jacobian rows (R_b, N_b, P), one array per bucket, with the
    speakers' offsets taken out where ``b.adapt`` is 1: each speaker's mean over the data
    frames of their recordings (in whichever buckets), less the mean over all frames. The
    offsets are fitted in closed form for every value of the other parameters (variable
    projection; exact for the Jacobian too, since an offset enters linearly with a constant
    basis), under the constraint that they average to zero over the frames: the speakers'
    common level is the phonemes' to fit (otherwise the rest target and every offset could
    trade it without end), and one speaker has no offset."""
    n = sum(spk.T @ m.sum(axis=1) for spk, m in zip(s.speaker, b.mask, strict=True))  # (S,)
    total = sum(jnp.tensordot(spk.T, x.sum(axis=1), axes=1)
                for spk, x in zip(s.speaker, xs, strict=True))  # (S,) or (S, P)
    extra = (1,) * (xs[0].ndim - 2)
    overall = total.sum(axis=0) / jnp.maximum(n.sum(), 1.0)
    mean = (total / jnp.maximum(n, 1.0).reshape((-1,) + extra) - overall) * (
        n > 0).reshape((-1,) + extra)
    out = []
    for spk, m, x in zip(s.speaker, b.mask, xs, strict=True):
        per = jnp.tensordot(spk, mean, axes=1)  # (R_b,) or (R_b, P)
        out.append(x - b.adapt * (m if x.ndim == 2 else m[:, :, None]) * per[:, None])
    return out


def _flat_rows(xs, P=None):
    """The buckets' residual rows (or Jacobian rows) one after the other. The padded frames'
    rows are zero and stay: they add nothing to the cost or to J^T J, and gathering the rows
    of the frames that exist would cost a third of a Jacobian."""
    return jnp.concatenate([x.reshape(-1) if P is None else x.reshape(-1, P) for x in xs])


#: the parameters whose derivatives :func:`_analytic_rows` writes down (no shape, no target
#: times or extents moved): the common case, the targets and the dominance functions
ANALYTIC = frozenset({"T", "a", "q_bw", "q_fw", "c_bw", "c_fw", "T_rate"})


def _analytic_rows(times, start, end, seg, drate, variant, kind_idx):
    """(k, N, n) dF(t) / d(segment value) of the parameters ``kind_idx``, written down: with
    w_i = R_i D_i, omega_i = w_i / sum w and F = sum omega_i T_i,

    * dF/dT_i = omega_i, dF/dT_rate_i = omega_i * drate;
    * for a parameter v of w_i's logarithm, dF/dv = omega_i (T_i - F) d(log w_i)/dv:
      1/a for ``a``, -|tau|^c for ``q`` and -q |tau|^c log|tau| for ``c`` (on its side).

    The same values as differentiating :func:`core.model.evaluate`, several times faster
    than the reverse pass through per-frame copies."""
    p = _seg_params(seg, drate)
    t_i, h_bw, h_fw = model.prepare(start, end, p, variant, jnp)
    tau = times[:, None] - t_i[None, :]
    neg = tau < 0
    at = jnp.abs(tau)
    q = jnp.where(neg, p["q_bw"], p["q_fw"])
    c = jnp.where(neg, p["c_bw"], p["c_fw"])
    pos = at > 0
    log_at = jnp.log(jnp.where(pos, at, 1.0))
    pw = jnp.where(pos, jnp.exp(c * log_at), 0.0)  # |tau|^c, 0 at tau = 0
    x = at / jnp.where(neg, h_bw, h_fw)
    x2 = x * x
    log_w = jnp.log(p["a"]) - q * pw - 6.0 * x2 * x2
    m = jax.lax.stop_gradient(jnp.max(log_w, axis=-1, keepdims=True))
    w = jnp.exp(log_w - m)
    omega = w / jnp.sum(w, axis=-1, keepdims=True)
    f = jnp.sum(omega * p["T"], axis=-1, keepdims=True)
    spread = omega * (p["T"] - f)
    rows = []
    for i in kind_idx:
        name = PARAM_NAMES[int(i)]
        if name == "T":
            rows.append(omega)
        elif name == "T_rate":
            rows.append(omega * drate)
        elif name == "a":
            rows.append(spread / p["a"])
        elif name.startswith("q_"):
            rows.append(-spread * pw * (neg if name == "q_bw" else ~neg))
        else:  # c_bw, c_fw
            rows.append(-spread * q * pw * log_at * (neg if name == "c_bw" else ~neg))
    return jnp.stack(rows)


def _make_fns(variant: str, use_shape: bool, kinds: tuple[str, ...]):
    """Residual and Jacobian for one channel; ``kinds``: the parameter names with a free
    entry (the Jacobian differentiates only those).

    Both map over the (padded) recordings, so the model appears once in the compiled graph.
    The Jacobian differentiates the per-frame copies of the parameters that enter the weights
    directly, and the per-frame copies of the target times and extents; the parameters that
    act through those alone (``dt``, ``k_R``) are then chained through the small per-recording
    Jacobian of :func:`core.model.prepare` (one forward pass per parameter), instead of
    recomputing the extents for every frame."""
    kind_idx = np.array([IDX[n] for n in kinds], dtype=np.int64)
    direct = [i for i in kind_idx if PARAM_NAMES[i] not in _PREPARED]
    via_pre = [i for i in kind_idx if PARAM_NAMES[i] in _PREPARED]
    analytic = not use_shape and set(kinds) <= ANALYTIC

    def rec_model(table, times, start, end, ph, valid, drate):
        """F(t) of one recording."""
        p = _seg_params(_rec_segments(table, ph, valid), drate)
        return model.evaluate(times, start, end, p, variant, shape=use_shape, xp=jnp)

    def rec_rows(table, dv_dg, P, b, times, start, end, ph, valid, drate, mask):
        """(N, P) the Jacobian rows of one recording's (weighted, masked) residuals."""
        N, n = times.shape[0], ph.shape[0]
        seg = _rec_segments(table, ph, valid)  # (K, n)
        if analytic:
            Gk = _analytic_rows(times, start, end, seg, drate, variant, kind_idx)
            return (mask * b.wdata)[:, None] * _gather(Gk, dv_dg, P, b, ph, valid, N)
        p = _seg_params(seg, drate)
        pre = model.prepare(start, end, p, variant, jnp)

        def f_rows(sp, pr):
            full = [jnp.broadcast_to(seg[i][None, :], (N, n)) for i in range(K)]
            for j, i in enumerate(direct):
                full[int(i)] = sp[j]
            return _rows_eval(times, start, end, _seg_params(full, drate), variant,
                              use_shape, pr)

        spread = jnp.broadcast_to(seg[np.array(direct, np.int64)][:, None, :],
                                  (len(direct), N, n))
        ones = jnp.ones((N,), times.dtype)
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
        return (mask * b.wdata)[:, None] * _gather(Gk, dv_dg, P, b, ph, valid, N)

    def _gather(Gk, dv_dg, P, b, ph, valid, N):
        """(N, P): each segment's value chained to its vector entry, the per-segment
        derivatives summed into the free parameters (index P = fixed; padding is fixed)."""
        Gk = Gk * dv_dg[kind_idx][:, ph][:, None, :]
        sel = jnp.where(valid[None, :], b.fidx[kind_idx][:, ph], P).reshape(-1)
        cols = jnp.transpose(Gk, (0, 2, 1)).reshape(-1, N)  # (k * n, N)
        return jax.ops.segment_sum(cols, sel, num_segments=P + 1)[:P].T

    def residual(g, b, s):
        table, _ = _table(g, b)
        parts = []
        for k in range(len(s.times)):
            f = _over_recordings(lambda *a: rec_model(table, *a), s.times[k], s.start[k],
                                 s.end[k], s.ph[k], s.valid[k], s.drate[k])
            parts.append(b.mask[k] * (f + b.rest[k][:, None] - b.obs[k]) * b.wdata)
        rows = _flat_rows(_project(parts, b, s))
        return jnp.concatenate([rows, b.regw * (g - b.g0)])

    def jacobian(g, b, s):
        table, dv_dg = _table(g, b)
        P = g.shape[0]
        parts = [_over_recordings(lambda *a: rec_rows(table, dv_dg, P, b, *a), s.times[k],
                                  s.start[k], s.end[k], s.ph[k], s.valid[k], s.drate[k],
                                  b.mask[k]) for k in range(len(s.times))]
        rows = _flat_rows(_project(parts, b, s), P)
        return jnp.concatenate([rows, jnp.diag(b.regw)], axis=0)

    def square_root(g, b, s):
        """(c, A): the residuals and Jacobian in square-root form (:mod:`.normal`)."""
        table, dv_dg = _table(g, b)
        P = g.shape[0]

        def one(times, start, end, ph, valid, drate, mask, rest, obs):
            x = mask * (rec_model(table, times, start, end, ph, valid, drate) + rest
                        - obs) * b.wdata
            J = rec_rows(table, dv_dg, P, b, times, start, end, ph, valid, drate, mask)
            return x, J, mask

        jtj, jtr, rr = jnp.zeros((P, P)), jnp.zeros(P), jnp.zeros(())
        col, res, n = [], [], []
        for k in range(len(s.times)):
            (R, N), m = s.times[k].shape, s.start[k].shape[1]
            a, bb, cc, co, re, nn = normal.summed_over_recordings(
                one, at_once(R, N * m), P, s.times[k], s.start[k], s.end[k], s.ph[k],
                s.valid[k], s.drate[k], b.mask[k], b.rest[k], b.obs[k])
            jtj, jtr, rr = jtj + a, jtr + bb, rr + cc
            col.append(co)
            res.append(re)
            n.append(nn)
        jtj, jtr, rr = normal.without_offsets(
            jtj, jtr, rr, jnp.concatenate(s.speaker), jnp.concatenate(col), jnp.concatenate(res),
            jnp.concatenate(n), b.adapt)
        c, A = normal.square_root_form(jtj, jtr, rr)
        return (jnp.concatenate([c, b.regw * (g - b.g0)]),
                jnp.concatenate([A, jnp.diag(b.regw)], axis=0))

    return residual, jacobian, square_root


_FNS: dict[tuple, tuple[ResidualFn, ResidualFn, Joint]] = {}
_FNS_LOCK = threading.Lock()


def _functions(variant: str, use_shape: bool, kinds: tuple[str, ...]
               ) -> tuple[ResidualFn, ResidualFn, Joint]:
    """(residual, jacobian, both in square-root form), built once per problem structure so
    that each compiles once."""
    key = (variant, use_shape, tuple(kinds))
    with _FNS_LOCK:
        if key not in _FNS:
            residual, jacobian, square_root = _make_fns(variant, use_shape, tuple(kinds))
            _FNS[key] = (residual, jacobian, Joint(square_root))
        return _FNS[key]


def problem_functions(variant: str, use_shape: bool, kinds: tuple[str, ...] = PARAM_NAMES
                      ) -> tuple[ResidualFn, ResidualFn]:
    """The (residual, jacobian) functions for a model variant and set of free parameter
    names, frame by frame: residual rows ``(R_b * N_b per bucket) + P``."""
    return _functions(variant, use_shape, kinds)[:2]


def solver_functions(variant: str, use_shape: bool, kinds: tuple[str, ...] = PARAM_NAMES
                     ) -> Joint:
    """The same problem in square-root form (:mod:`.normal`), what the solvers are given:
    ``(c, A)`` of ``2 P + 1`` rows, the data's ``P + 1`` first and the prior's ``P`` last,
    with the cost, gradient and Gauss-Newton matrix of :func:`problem_functions`'s but
    summed over the recordings, never held frame by frame, from one computation."""
    return _functions(variant, use_shape, kinds)[2]


def batch_arrays(problem: Problem, n_starts: int) -> Batched:
    """The problem's :class:`Batched` rows, each repeated ``n_starts`` times, as jax arrays."""
    return jax.tree.map(lambda a: jnp.asarray(np.repeat(np.asarray(a), n_starts, axis=0)),
                        problem.batched)


def shared_arrays(problem: Problem) -> Shared:
    """The problem's :class:`Shared` arrays as jax arrays."""
    return jax.tree.map(jnp.asarray, problem.shared)
