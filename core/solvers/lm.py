"""Levenberg-Marquardt (:class:`jaxopt.LevenbergMarquardt`) on the sin bound transform: the
one module that knows jaxopt.

The box ``lower <= x <= upper`` becomes unconstrained coordinates ``z`` with
``x = lower + (upper - lower) (1 + sin z) / 2`` (as in MINUIT): every ``z`` is inside the
box, and a bound is a smooth stationary point, so a parameter that wants to go past its
bound converges onto it. One jitted LM step over the batch (elements in turn, a finished
one skipped) is driven from a Python loop, which is where time caps, cancellation and
progress reports are checked. The state at the seed is made by that step too (from a state
that moves nowhere), so the model's pass is compiled once per problem structure.
"""

from __future__ import annotations

import threading
import time
from typing import Any

import jax
import jax.numpy as jnp
import numpy as np

from ..status import Status
from .base import Joint, ResidualFn, Solution, cached, pair_fn

#: the backend name sessions store
BACKEND = "jaxopt"


#: a seed exactly on a bound starts this fraction of the box inside it (sin has zero slope on
#: the bound itself, so it could never leave it)
EDGE = 1e-6


def _to_x(z: Any, lo: Any, width: Any) -> Any:
    return lo + width * 0.5 * (1.0 + jnp.sin(z))


def _dx_dz(z: Any, width: Any) -> Any:
    return width * 0.5 * jnp.cos(z)


def _to_z(x: np.ndarray, lo: np.ndarray, width: np.ndarray) -> np.ndarray:
    safe = np.where(width > 0, width, 1.0)
    u = np.where(width > 0, (x - lo) / safe, 0.5)
    return np.arcsin(np.clip(2.0 * u - 1.0, -1.0 + 2 * EDGE, 1.0 - 2 * EDGE))


def _jaxopt_fns(residual_fn: ResidualFn | Joint, jac_fn: ResidualFn | None) -> Any:
    """(start, step), batched over the leading axis, in coordinates ``y = z * scale``: the
    step jitted, the start (the state at the seed) made by it.

    ``scale`` is all ones: scaling by the Jacobian's column norms (Marquardt's diagonal) was
    measured to converge worse on the model's problems, whose weakly determined directions
    then take large steps."""
    return cached(("jaxopt", residual_fn, jac_fn), lambda: _build_jaxopt(residual_fn, jac_fn))


def _build_jaxopt(residual_fn: ResidualFn | Joint, jac_fn: ResidualFn | None) -> Any:
    import jaxopt

    pair = pair_fn(residual_fn, jac_fn)
    traced = threading.local()

    def pair_y(y, lo, width, scale, b, s):
        # jaxopt asks for the residuals, then again with its aux, then the Jacobian, all at
        # one point: within a trace, the same arguments reuse what was traced (one model
        # pass where XLA would not always see that the three are the same)
        args = jax.tree.leaves((y, lo, width, scale, b, s))
        memo = traced.__dict__.setdefault("memo", [])
        for seen, out in memo:
            if len(seen) == len(args) and all(u is v for u, v in zip(seen, args, strict=True)):
                return out
        z = y / scale
        r, J = pair(_to_x(z, lo, width), b, s)
        out = (r, J * (_dx_dz(z, width) / scale)[None, :])
        memo.append((args, out))
        return out

    def r_y(*a):
        return pair_y(*a)[0]

    def j_y(*a):
        return pair_y(*a)[1]

    def tracing(fn):
        def wrapped(*a):
            traced.memo = []  # a new trace: nothing of the last one may be reused
            try:
                return fn(*a)
            finally:
                traced.memo = []
        return wrapped

    solver = jaxopt.LevenbergMarquardt(
        residual_fun=r_y, materialize_jac=True, solver="cholesky",
        damping_parameter=1.0, maxiter=1, jit=False,
    )
    # jaxopt 0.8.5 ignores ``jac_fun`` when the Jacobian is materialised: set it directly
    object.__setattr__(solver, "_jac_fun", j_y)
    def typed(st):
        # the same dtypes before and after an update, so the step compiles once
        return st._replace(increase_factor=jnp.asarray(st.increase_factor, jnp.float64),
                           iter_num=jnp.asarray(st.iter_num, jnp.int64))

    # The batch elements go one after the other (lax.map), not side by side (vmap): each
    # element's Jacobian intermediates then stay in cache (measured ~2.5x faster on the demo
    # session's seven channels), the body still compiles once, and an element that is done
    # skips its update altogether (a real branch, which under vmap would be a select).
    def init(y, lo, width, scale, b, s):  # jaxopt's start state: only its shapes are taken
        return jax.lax.map(lambda a: typed(solver.init_state(*a, s)), (y, lo, width, scale, b))

    def step(y, st, done, lo, width, scale, b, s):
        def one(a):
            y, st, d, lo, width, scale, b = a

            def update():
                y_new, st_new = solver.update(y, st, lo, width, scale, b, s)
                return y_new, typed(st_new)

            return jax.lax.cond(d, lambda: (y, st), update)

        return jax.lax.map(one, (y, st, done, lo, width, scale, b))

    step = jax.jit(tracing(step))
    shapes: dict[Any, Any] = {}

    def start(y, lo, width, scale, damping, b, s):
        # What ``init`` gives, made by the step itself (one compiled model pass, not two): a
        # step from a state without gradient moves nowhere and, its gain infinite, takes the
        # residuals, Jacobian, J^T J and gradient at ``y`` as jaxopt's init_state does
        args = (y, lo, width, scale, damping, b, s)
        key = tuple((a.shape, a.dtype) for a in jax.tree.leaves(args)), \
            jax.tree.structure(args)
        if key not in shapes:  # traced, never compiled
            shapes[key] = jax.eval_shape(tracing(init), y, lo, width, scale, b, s)
        blank = jax.tree.map(lambda a: jnp.zeros(a.shape, a.dtype), shapes[key])
        blank = blank._replace(value=jnp.full_like(blank.value, jnp.inf),
                               damping_factor=jnp.ones_like(blank.damping_factor),
                               increase_factor=jnp.full_like(blank.increase_factor, 2.0))
        _, st = step(y, blank, jnp.zeros(y.shape[0], bool), lo, width, scale, b, s)
        top = jnp.max(jnp.diagonal(st.jtj, axis1=1, axis2=2), axis=1)
        return st._replace(damping_factor=top * damping, iter_num=jnp.zeros_like(st.iter_num),
                           delta=jnp.zeros_like(st.delta))

    return start, step


def remaining_decrease(jtj: np.ndarray, gradient: np.ndarray,
                       which: np.ndarray | None = None) -> np.ndarray:
    """(B,) the cost decrease a full Gauss-Newton step would still give at each point,
    ``g^T (J^T J)^+ g / 2`` (the Newton decrement; directions J^T J does not determine give
    none): below the convergence tolerance, no step can gain more than that, whether the
    last one was taken or not (a point at its minimum has its steps rejected for rounding
    alone). ``which``: (B,) the points to work it out for (default all; the others inf)."""
    out = np.full(jtj.shape[0], np.inf)
    for b in range(jtj.shape[0]) if which is None else np.flatnonzero(which):
        g = gradient[b]
        if not (np.all(np.isfinite(jtj[b])) and np.all(np.isfinite(g))):
            continue  # inf
        step = np.linalg.lstsq(jtj[b], g, rcond=1e-13)[0]
        out[b] = 0.5 * float(g @ step)
    return out


def solve(residual_fn: ResidualFn | Joint, jac_fn: ResidualFn | None, x0: np.ndarray,
          lower: np.ndarray, upper: np.ndarray, batched: Any, shared: Any, max_iter: int,
          max_time_s: float | None, ftol: float, cancel: Any, progress: Any,
          damping: float) -> Solution:
    """One batch (see :class:`core.solvers.Solver`); ``damping``: the initial damping,
    relative to the largest diagonal entry of J^T J."""
    t0 = time.perf_counter()
    B, P = x0.shape
    start, step = _jaxopt_fns(residual_fn, jac_fn)
    width = upper - lower
    z0 = _to_z(x0, lower, width)
    lo_j, w_j = jnp.asarray(lower), jnp.asarray(width)
    n_evals = np.zeros(B, dtype=int)
    n_jac = np.zeros(B, dtype=int)
    n_iter = np.zeros(B, dtype=int)

    def result(x, cost, cost0, status, statuses, message, jac=None, residual=None):
        return Solution(x=x, cost=cost, cost0=cost0, status=status, statuses=tuple(statuses),
                        n_iter=n_iter, n_evals=n_evals, n_jac=n_jac,
                        elapsed_s=time.perf_counter() - t0, message=message,
                        backend=BACKEND, jac=jac, residual=residual)

    try:
        scale = jnp.ones_like(jnp.asarray(z0))
        y = jnp.asarray(z0) * scale
        state = start(y, lo_j, w_j, scale, jnp.full((B,), float(damping)), batched, shared)
        value = np.asarray(state.value, dtype=float)
    except Exception as exc:  # noqa: BLE001 - reported, never raised
        nan = np.full(B, np.nan)
        return result(x0.copy(), nan, nan, Status.FAILED, [Status.FAILED] * B,
                      f"the residuals could not be evaluated: {exc}")
    n_evals += 1
    n_jac += 1
    cost0 = value.copy()
    if not np.all(np.isfinite(cost0)):
        return result(x0.copy(), cost0, cost0, Status.NON_FINITE, [Status.NON_FINITE] * B,
                      "the cost is not finite at the seed; nothing was changed")
    done = np.zeros(B, dtype=bool)
    rejected = np.zeros(B, dtype=int)
    statuses = [Status.MAX_ITER] * B
    status = Status.MAX_ITER
    message = f"stopped after {max_iter} iterations"
    hist: list[np.ndarray] = [value]
    window, window_ftol = 10, 1e-5
    for it in range(max_iter):
        if cancel is not None and cancel.is_set():
            status, message = Status.CANCELLED, f"cancelled after {it} iterations"
            break
        if max_time_s is not None and time.perf_counter() - t0 > max_time_s:
            status, message = Status.TIME, f"stopped at the time cap ({max_time_s:g} s)"
            break
        y_new, state_new = step(y, state, jnp.asarray(done), lo_j, w_j, scale, batched, shared)
        v_new = np.asarray(state_new.value, dtype=float)
        active = ~done
        n_evals[active] += 2
        n_jac[active] += 1
        n_iter[active] += 1
        if not np.all(np.isfinite(v_new[active])):
            return result(x0.copy(), cost0, cost0, Status.NON_FINITE, [Status.NON_FINITE] * B,
                          f"the cost became non-finite at iteration {it + 1}; the seed is kept")
        accepted = v_new < value
        rel = np.where(value > 0, (value - v_new) / np.where(value > 0, value, 1.0), 0.0)
        rejected = np.where(accepted, 0, rejected + 1)
        hist.append(v_new)
        slow = np.zeros(B, dtype=bool)
        if len(hist) > window:
            old = hist[-window - 1]
            slow = (old - v_new) <= window_ftol * np.maximum(v_new, 1e-300)
        left = remaining_decrease(np.asarray(state_new.jtj, dtype=float),
                                  np.asarray(state_new.gradient, dtype=float), active)
        conv = active & ((accepted & (rel < ftol)) | (left <= ftol * v_new) | (rejected >= 12)
                         | (v_new <= 1e-30) | slow)
        for b in np.flatnonzero(conv):
            statuses[b] = Status.CONVERGED
        done |= conv
        y, state, value = y_new, state_new, v_new
        if progress is not None:
            progress({"iteration": it + 1, "cost": value.tolist(),
                      "best_cost": float(np.min(value)), "n_evals": int(n_evals.sum()),
                      "elapsed_s": time.perf_counter() - t0, "backend": "jaxopt"})
        if done.all():
            status, message = Status.CONVERGED, f"converged after {it + 1} iterations"
            break
    if status.stopped_early:
        statuses = [s if d else status for s, d in zip(statuses, done, strict=True)]
    z = np.asarray(y / scale, dtype=float)
    x = np.clip(np.asarray(_to_x(z, lo_j, w_j), dtype=float), lower, upper)
    # the Jacobian at the end, back in x units (columns with a vanishing dx/dy are on a bound)
    dxdy = np.asarray(_dx_dz(z, w_j), dtype=float) / np.asarray(scale, dtype=float)
    with np.errstate(divide="ignore", invalid="ignore"):
        jac_x = np.asarray(state.jac, dtype=float) / np.where(
            np.abs(dxdy) > 0, dxdy, np.nan)[:, None, :]
    return result(x, value, cost0, status, statuses, message, jac_x,
                  np.asarray(state.residual, dtype=float))
