"""scipy's trust-region reflective least squares (:func:`scipy.optimize.least_squares`) with
the jax Jacobian, one batch element after the other."""

from __future__ import annotations

import time
from typing import Any

import jax
import jax.numpy as jnp
import numpy as np

from ..status import Status
from .base import Joint, ResidualFn, Solution, cached, element, pair_fn

#: the backend name sessions store
BACKEND = "scipy"


def _scipy_fns(residual_fn: ResidualFn | Joint, jac_fn: ResidualFn | None) -> Any:
    def build() -> Any:
        pair = pair_fn(residual_fn, jac_fn)
        return (jax.jit(lambda x, b, s: pair(x, b, s)[0]),
                jax.jit(lambda x, b, s: pair(x, b, s)[1]), jax.jit(pair))

    return cached(("scipy", residual_fn, jac_fn), build)


def solve(residual_fn: ResidualFn | Joint, jac_fn: ResidualFn | None, x0: np.ndarray,
          lower: np.ndarray, upper: np.ndarray, batched: Any, shared: Any, max_iter: int,
          max_time_s: float | None, ftol: float, cancel: Any, progress: Any) -> Solution:
    """One batch (see :class:`core.solvers.Solver`); ``max_iter`` caps residual
    evaluations."""
    from scipy.optimize import least_squares

    t0 = time.perf_counter()
    B, P = x0.shape
    fun_j, jac_j, pair_j = _scipy_fns(residual_fn, jac_fn)
    joint = isinstance(residual_fn, Joint)  # its Jacobian comes with the residuals: kept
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
        bb = element(batched, b)
        counter = {"f": 0, "j": 0, "best": np.inf, "x": x0[b].copy()}

        def fun(x, bb=bb, counter=counter):
            if joint:
                r, J = pair_j(jnp.asarray(x), bb, shared)
                counter["last"] = (np.array(x, dtype=float), J)
            else:
                r = fun_j(jnp.asarray(x), bb, shared)
            r = np.asarray(r, dtype=float)
            counter["f"] += 1
            c = 0.5 * float(r @ r)
            if np.isfinite(c) and c < counter["best"]:
                counter["best"], counter["x"] = c, np.array(x, dtype=float)
            return r

        def jac(x, bb=bb, counter=counter):
            counter["j"] += 1
            last = counter.get("last")
            if last is not None and np.array_equal(last[0], x):
                return np.asarray(last[1], dtype=float)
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
                bb = element(batched, b)
                jacs.append(np.asarray(jac_j(jnp.asarray(xs[b]), bb, shared), dtype=float))
                ress.append(np.asarray(fun_j(jnp.asarray(xs[b]), bb, shared), dtype=float))
            jac_all, res_all = np.stack(jacs), np.stack(ress)
        except Exception:  # noqa: BLE001 - statistics are optional
            jac_all = res_all = None
    return Solution(x=xs, cost=cost, cost0=cost0, status=status, statuses=tuple(statuses),
                    n_iter=n_iter, n_evals=n_evals, n_jac=n_jac,
                    elapsed_s=time.perf_counter() - t0, message=message,
                    backend=BACKEND, jac=jac_all, residual=res_all)
