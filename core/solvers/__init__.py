"""Bounded nonlinear least squares as values: a solver object and one ``solve``.

A solver minimises ``0.5 * ||r(x)||^2`` for a batch of independent problems ``x[b]`` (shape
``(B, P)``) inside boxes ``lower <= x <= upper`` and returns a frozen :class:`Solution`. It
never raises for numerical trouble: a non-finite cost, a time or iteration cap, a
cancellation are reported in its :class:`Status`. Two solvers:

* :class:`LevenbergMarquardt` (backend ``"jaxopt"``, the default, :mod:`.lm`):
  :class:`jaxopt.LevenbergMarquardt` on the smooth periodic bound transform
  ``x = lower + (upper - lower) (1 + sin z) / 2``; a seed exactly on a bound starts
  :data:`EDGE` of the box inside it. Jitted functions are cached per residual function and
  array shapes (:mod:`.base`), so repeated fits of problems of the same structure compile
  once.
* :class:`TrustRegionReflective` (backend ``"scipy"``, :mod:`.trf`):
  :func:`scipy.optimize.least_squares` (trust-region reflective) with the jax Jacobian, one
  batch element after the other.

A problem whose residuals and Jacobian come from one computation is given as a
:class:`Joint`. :func:`solver_for` maps a backend name to its solver. Nothing here knows
about the coarticulation model: jaxopt could be replaced in :mod:`.lm` alone.
"""

from __future__ import annotations

import threading
from dataclasses import dataclass
from typing import Any, ClassVar, Protocol

import numpy as np

from ..status import Status
from . import lm, trf
from .base import Joint, ProgressFn, ResidualFn, Solution
from .lm import EDGE

__all__ = ["BACKENDS", "EDGE", "Joint", "LevenbergMarquardt", "Solution", "Solver", "Status",
           "TrustRegionReflective", "solver_for"]


class Solver(Protocol):
    """A bounded least-squares solver: a value whose :meth:`solve` runs one batch.

    ``residual_fn(x, batched, shared)`` (and ``jac_fn``, the ``(M, P)`` Jacobian, default
    ``jax.jacfwd``; or a :class:`Joint` of both) must be jax-traceable and are best module-level
    functions, so that the compiled solver is reused. Only ``r.r``, ``J^T r`` and ``J^T J``
    matter: any ``(r, J)`` with the same three gives the same steps. ``x0``, ``lower``,
    ``upper``: ``(B, P)`` (bounds may also be ``(P,)``); ``x0`` must lie in the box.
    ``batched``: pytree of arrays with leading axis ``B``; ``shared``: pytree used as is by
    every element. ``max_iter`` caps the iterations (or evaluations, see the solver),
    ``max_time_s`` the wall time; ``ftol`` is the relative cost decrease counted as converged;
    ``cancel`` is polled once per iteration; ``progress`` gets ``{"iteration", "cost",
    "best_cost", "n_evals", "elapsed_s", "backend"}`` once per iteration.
    """

    backend: ClassVar[str]

    def solve(self, residual_fn: ResidualFn | Joint, x0: np.ndarray, lower: np.ndarray,
              upper: np.ndarray, *, jac_fn: ResidualFn | None = None, batched: Any = None,
              shared: Any = None, max_iter: int = 200, max_time_s: float | None = None,
              ftol: float = 1e-9, cancel: threading.Event | None = None,
              progress: ProgressFn | None = None) -> Solution: ...


class _BoxSolver:
    """What the solvers share: :meth:`solve` checks the inputs, then runs :meth:`_run`."""

    backend: ClassVar[str]

    def solve(self, residual_fn: ResidualFn | Joint, x0: np.ndarray, lower: np.ndarray,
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
    backend: ClassVar[str] = lm.BACKEND

    def _run(self, *args: Any) -> Solution:
        return lm.solve(*args, self.damping)


@dataclass(frozen=True)
class TrustRegionReflective(_BoxSolver):
    """scipy's trust-region reflective least squares with the jax Jacobian; ``max_iter`` caps
    residual evaluations."""

    backend: ClassVar[str] = trf.BACKEND

    def _run(self, *args: Any) -> Solution:
        return trf.solve(*args)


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
