"""Bounded nonlinear least squares as values: a solver object and one ``solve``.

A solver minimises ``0.5 * ||r(x)||^2`` for a batch of independent problems ``x[b]`` (shape
``(B, P)``) inside boxes ``lower <= x <= upper`` and returns a frozen :class:`Solution`. It
never raises for numerical trouble: a non-finite cost, a time or iteration cap, a
cancellation are reported in its :class:`Status`. Two solvers:

* :class:`LevenbergMarquardt` (backend ``"jaxopt"``, the default):
  :class:`jaxopt.LevenbergMarquardt` on unconstrained coordinates ``z`` with the smooth
  periodic bound transform ``x = lower + (upper - lower) (1 + sin z) / 2`` (as in MINUIT):
  every ``z`` is inside the box, and a bound is a smooth stationary point, so a parameter
  that wants to go past its bound converges onto it. A seed exactly on a bound starts
  :data:`EDGE` of the box inside it. One jitted LM step over the batch (elements in turn, a
  finished one skipped) is driven from a Python loop, which is where time caps,
  cancellation and progress reports are checked. Jitted functions are cached per residual
  function and array shapes, so repeated fits of problems of the same structure compile once.
* :class:`TrustRegionReflective` (backend ``"scipy"``): :func:`scipy.optimize.least_squares`
  (trust-region reflective) with the jax Jacobian, one batch element after the other.

:func:`solver_for` maps a backend name to its solver. Nothing here knows about the
coarticulation model: jaxopt could be replaced in this module alone.
"""

from __future__ import annotations

import threading
import time
from collections.abc import Callable
from dataclasses import dataclass, field
from typing import Any, ClassVar, Protocol

import jax
import jax.numpy as jnp
import numpy as np

from .status import Status

jax.config.update("jax_enable_x64", True)

__all__ = ["BACKENDS", "EDGE", "LevenbergMarquardt", "Solution", "Solver", "Status",
           "TrustRegionReflective", "solver_for"]

ResidualFn = Callable[[Any, Any, Any], Any]  # (x (P,), batched args, shared args) -> r (M,)
ProgressFn = Callable[[dict[str, Any]], Any]


@dataclass(frozen=True)
class Solution:
    """Outcome of a solve. Arrays have a leading batch axis ``B``.

    ``x``: final parameters (the seed ``x0`` when the status is not usable); ``cost`` /
    ``cost0``: ``0.5 ||r||^2`` at ``x`` / at ``x0``; ``n_evals``: residual evaluations;
    ``n_jac``: Jacobian evaluations; ``n_iter``: iterations; ``status`` for the whole batch,
    ``statuses`` per element; ``jac`` / ``residual``: the Jacobian (in ``x`` units) and the
    residuals at ``x`` (None when not available).
    """

    x: np.ndarray
    cost: np.ndarray
    cost0: np.ndarray
    status: Status
    statuses: tuple[Status, ...]
    n_iter: np.ndarray
    n_evals: np.ndarray
    n_jac: np.ndarray
    elapsed_s: float
    message: str
    backend: str
    jac: np.ndarray | None = field(default=None, repr=False)
    residual: np.ndarray | None = field(default=None, repr=False)


class Solver(Protocol):
    """A bounded least-squares solver: a value whose :meth:`solve` runs one batch.

    ``residual_fn(x, batched, shared)`` (and ``jac_fn``, the ``(M, P)`` Jacobian, default
    ``jax.jacfwd``) must be jax-traceable and are best module-level functions, so that the
    compiled solver is reused. ``x0``, ``lower``, ``upper``: ``(B, P)`` (bounds may also be
    ``(P,)``); ``x0`` must lie in the box. ``batched``: pytree of arrays with leading axis
    ``B``; ``shared``: pytree used as is by every element. ``max_iter`` caps the iterations
    (or evaluations, see the solver), ``max_time_s`` the wall time; ``ftol`` is the relative
    cost decrease counted as converged; ``cancel`` is polled once per iteration;
    ``progress`` gets ``{"iteration", "cost", "best_cost", "n_evals", "elapsed_s",
    "backend"}`` once per iteration.
    """

    backend: ClassVar[str]

    def solve(self, residual_fn: ResidualFn, x0: np.ndarray, lower: np.ndarray,
              upper: np.ndarray, *, jac_fn: ResidualFn | None = None, batched: Any = None,
              shared: Any = None, max_iter: int = 200, max_time_s: float | None = None,
              ftol: float = 1e-9, cancel: threading.Event | None = None,
              progress: ProgressFn | None = None) -> Solution: ...


class _BoxSolver:
    """What the solvers share: :meth:`solve` checks the inputs, then runs :meth:`_run`."""

    backend: ClassVar[str]

    def solve(self, residual_fn: ResidualFn, x0: np.ndarray, lower: np.ndarray,
              upper: np.ndarray, *, jac_fn: ResidualFn | None = None, batched: Any = None,
              shared: Any = None, max_iter: int = 200, max_time_s: float | None = None,
              ftol: float = 1e-9, cancel: threading.Event | None = None,
              progress: ProgressFn | None = None) -> Solution:
        """See :class:`Solver`."""
        x0, lower, upper, batched, shared = _check_inputs(x0, lower, upper, batched, shared)
        return self._run(residual_fn, jac_fn, x0, lower, upper, batched, shared, max_iter,
                         max_time_s, ftol, cancel, progress)

    def _run(self, *args: Any) -> Solution:
        raise NotImplementedError


@dataclass(frozen=True)
class LevenbergMarquardt(_BoxSolver):
    """Levenberg-Marquardt (jaxopt) on the sin bound transform; ``max_iter`` caps iterations.
    ``damping``: the initial damping, relative to the largest diagonal entry of J^T J."""

    damping: float = 1e-6
    backend: ClassVar[str] = "jaxopt"

    def _run(self, *args: Any) -> Solution:
        return _solve_jaxopt(*args, self.damping)


@dataclass(frozen=True)
class TrustRegionReflective(_BoxSolver):
    """scipy's trust-region reflective least squares with the jax Jacobian; ``max_iter`` caps
    residual evaluations."""

    backend: ClassVar[str] = "scipy"

    def _run(self, *args: Any) -> Solution:
        return _solve_scipy(*args)


#: backend names (as sessions store them) and their solvers
BACKENDS: dict[str, type[LevenbergMarquardt] | type[TrustRegionReflective]] = {
    cls.backend: cls for cls in (LevenbergMarquardt, TrustRegionReflective)
}


def solver_for(backend: str, damping: float = 1e-6) -> Solver:
    """The solver of a backend name (a key of :data:`BACKENDS`); ValueError otherwise."""
    if backend == LevenbergMarquardt.backend:
        return LevenbergMarquardt(damping=damping)
    if backend == TrustRegionReflective.backend:
        return TrustRegionReflective()
    raise ValueError(f"unknown backend {backend!r} (expected one of {', '.join(BACKENDS)})")


def _check_inputs(x0, lower, upper, batched, shared):
    """The common inputs as float arrays of shape (B, P); ValueError if x0 is outside."""
    x0 = np.atleast_2d(np.asarray(x0, dtype=float))
    B, P = x0.shape
    lower = np.broadcast_to(np.asarray(lower, dtype=float), (B, P)).copy()
    upper = np.broadcast_to(np.asarray(upper, dtype=float), (B, P)).copy()
    if np.any(lower > upper) or np.any(x0 < lower) or np.any(x0 > upper):
        raise ValueError("x0 must lie inside lower <= x <= upper")
    batched = {} if batched is None else batched
    shared = {} if shared is None else shared
    return x0, lower, upper, batched, shared


# -- the bound transform ---------------------------------------------------------------------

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


# -- cached jitted pieces -------------------------------------------------------------------

_CACHE: dict[tuple, Any] = {}
_CACHE_LOCK = threading.Lock()


def _jaxopt_fns(residual_fn: ResidualFn, jac_fn: ResidualFn | None) -> Any:
    """(init, step) jitted and batched over the leading axis, in coordinates ``y = z * scale``.

    ``scale`` is all ones: scaling by the Jacobian's column norms (Marquardt's diagonal) was
    measured to converge worse on the model's problems, whose weakly determined directions
    then take large steps."""
    return _cached(("jaxopt", residual_fn, jac_fn), lambda: _build_jaxopt(residual_fn, jac_fn))


def _build_jaxopt(residual_fn: ResidualFn, jac_fn: ResidualFn | None) -> Any:
    import jaxopt

    jac = jac_fn if jac_fn is not None else jax.jacfwd(residual_fn, argnums=0)

    def r_y(y, lo, width, scale, b, s):
        return residual_fn(_to_x(y / scale, lo, width), b, s)

    def j_y(y, lo, width, scale, b, s):
        z = y / scale
        return jac(_to_x(z, lo, width), b, s) * (_dx_dz(z, width) / scale)[None, :]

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
    def init(y, lo, width, scale, damping, b, s):
        st = jax.lax.map(lambda a: typed(solver.init_state(*a, s)), (y, lo, width, scale, b))
        # the initial damping is damping * max(diag(J^T J)) (an argument: no recompile)
        return st._replace(damping_factor=st.damping_factor * damping)

    def step(y, st, done, lo, width, scale, b, s):
        def one(a):
            y, st, d, lo, width, scale, b = a

            def update():
                y_new, st_new = solver.update(y, st, lo, width, scale, b, s)
                return y_new, typed(st_new)

            return jax.lax.cond(d, lambda: (y, st), update)

        return jax.lax.map(one, (y, st, done, lo, width, scale, b))

    return jax.jit(init), jax.jit(step)


def _cached(key: tuple, build: Callable[[], Any]) -> Any:
    """The compiled functions for ``key``, built once (thread-safe: the GUI fits in a
    worker thread while tests and the command line fit on the main one)."""
    with _CACHE_LOCK:
        hit = _CACHE.get(key)
    if hit is not None:
        return hit
    out = build()
    with _CACHE_LOCK:
        return _CACHE.setdefault(key, out)


def _scipy_fns(residual_fn: ResidualFn, jac_fn: ResidualFn | None) -> Any:
    def build() -> Any:
        jac = jac_fn if jac_fn is not None else jax.jacfwd(residual_fn, argnums=0)
        return jax.jit(residual_fn), jax.jit(jac)

    return _cached(("scipy", residual_fn, jac_fn), build)


def _element(tree: Any, i: int) -> Any:
    return jax.tree.map(lambda a: a[i], tree)


# -- the two solvers ----------------------------------------------------------------

def _solve_jaxopt(residual_fn, jac_fn, x0, lower, upper, batched, shared, max_iter,
                  max_time_s, ftol, cancel, progress, damping) -> Solution:
    t0 = time.perf_counter()
    B, P = x0.shape
    init, step = _jaxopt_fns(residual_fn, jac_fn)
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
                        backend=LevenbergMarquardt.backend, jac=jac, residual=residual)

    try:
        scale = jnp.ones_like(jnp.asarray(z0))
        y = jnp.asarray(z0) * scale
        state = init(y, lo_j, w_j, scale, jnp.full((B,), float(damping)), batched, shared)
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
        conv = active & ((accepted & (rel < ftol)) | (rejected >= 12) | (v_new <= 1e-30)
                         | slow)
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


def _solve_scipy(residual_fn, jac_fn, x0, lower, upper, batched, shared, max_iter,
                 max_time_s, ftol, cancel, progress) -> Solution:
    from scipy.optimize import least_squares

    t0 = time.perf_counter()
    B, P = x0.shape
    fun_j, jac_j = _scipy_fns(residual_fn, jac_fn)
    xs = x0.copy()
    cost = np.full(B, np.nan)
    cost0 = np.full(B, np.nan)
    n_evals = np.zeros(B, dtype=int)
    n_jac = np.zeros(B, dtype=int)
    n_iter = np.zeros(B, dtype=int)
    statuses: list[Status] = []
    status = Status.CONVERGED
    message = "converged"
    for b in range(B):
        bb = _element(batched, b)
        counter = {"f": 0, "j": 0, "best": np.inf, "x": x0[b].copy()}

        def fun(x, bb=bb, counter=counter):
            r = np.asarray(fun_j(jnp.asarray(x), bb, shared), dtype=float)
            counter["f"] += 1
            c = 0.5 * float(r @ r)
            if np.isfinite(c) and c < counter["best"]:
                counter["best"], counter["x"] = c, np.array(x, dtype=float)
            return r

        def jac(x, bb=bb, counter=counter):
            counter["j"] += 1
            return np.asarray(jac_j(jnp.asarray(x), bb, shared), dtype=float)

        stop = {"why": None}

        def callback(intermediate_result, stop=stop, counter=counter):
            if cancel is not None and cancel.is_set():
                stop["why"] = Status.CANCELLED
                return True
            if max_time_s is not None and time.perf_counter() - t0 > max_time_s:
                stop["why"] = Status.TIME
                return True
            if progress is not None:
                progress({"iteration": counter["j"], "cost": [counter["best"]],
                          "best_cost": counter["best"], "n_evals": counter["f"],
                          "elapsed_s": time.perf_counter() - t0, "backend": "scipy"})
            return False

        try:
            r0 = fun(x0[b])
            cost0[b] = 0.5 * float(r0 @ r0)
            if not np.isfinite(cost0[b]):
                statuses.append(Status.NON_FINITE)
                n_evals[b] = counter["f"]
                continue
            width = upper[b] - lower[b]
            free = width > 0
            if not free.any():
                statuses.append(Status.CONVERGED)
                cost[b] = cost0[b]
                continue
            # scipy wants strictly lower < upper: solve over the parameters with room only
            idx = np.flatnonzero(free)
            base = x0[b].copy()

            def f_sub(xf, base=base, idx=idx):
                x = base.copy()
                x[idx] = xf
                return fun(x)

            def j_sub(xf, base=base, idx=idx):
                x = base.copy()
                x[idx] = xf
                return jac(x)[:, idx]

            sol = least_squares(
                f_sub, x0[b, idx], jac=j_sub, bounds=(lower[b, idx], upper[b, idx]),
                method="trf", x_scale=width[idx], ftol=ftol, xtol=1e-10, gtol=1e-10,
                max_nfev=max_iter, callback=callback,
            )
            x_b = base.copy()
            x_b[idx] = sol.x
            r = np.asarray(fun_j(jnp.asarray(x_b), bb, shared), dtype=float)
            c = 0.5 * float(r @ r)
            if not np.isfinite(c):
                statuses.append(Status.NON_FINITE)
                continue
            xs[b], cost[b] = x_b, c
            n_iter[b] = sol.nfev
            if stop["why"]:
                statuses.append(stop["why"])
            elif sol.status == 0:
                statuses.append(Status.MAX_ITER)
            elif sol.status > 0:
                statuses.append(Status.CONVERGED)
            else:
                statuses.append(Status.FAILED)
        except Exception as exc:  # noqa: BLE001 - reported, never raised
            statuses.append(Status.FAILED)
            message = f"scipy least_squares failed: {exc}"
        finally:
            n_evals[b] = counter["f"]
            n_jac[b] = counter["j"]
        if statuses[-1].stopped_early:
            statuses.extend([statuses[-1]] * (B - b - 1))
            break
    for s in (Status.NON_FINITE, Status.FAILED, Status.CANCELLED, Status.TIME,
              Status.MAX_ITER):
        if s in statuses:
            status = s
            break
    if status is Status.NON_FINITE:
        xs, cost = x0.copy(), cost0.copy()
        message = "the cost is not finite; the seed is kept"
    elif status is Status.FAILED:
        xs, cost = x0.copy(), cost0.copy()
    elif status is not Status.CONVERGED:
        message = {Status.CANCELLED: "cancelled",
                   Status.TIME: f"stopped at the time cap ({max_time_s} s)",
                   Status.MAX_ITER: f"stopped after {max_iter} evaluations"}[status]
    bad = np.isnan(cost)
    cost[bad] = cost0[bad]
    jac_all = res_all = None
    if status.usable:
        try:
            jacs, ress = [], []
            for b in range(B):
                bb = _element(batched, b)
                jacs.append(np.asarray(jac_j(jnp.asarray(xs[b]), bb, shared), dtype=float))
                ress.append(np.asarray(fun_j(jnp.asarray(xs[b]), bb, shared), dtype=float))
            jac_all, res_all = np.stack(jacs), np.stack(ress)
        except Exception:  # noqa: BLE001 - statistics are optional
            jac_all = res_all = None
    return Solution(x=xs, cost=cost, cost0=cost0, status=status, statuses=tuple(statuses),
                    n_iter=n_iter, n_evals=n_evals, n_jac=n_jac,
                    elapsed_s=time.perf_counter() - t0, message=message,
                    backend=TrustRegionReflective.backend, jac=jac_all, residual=res_all)
