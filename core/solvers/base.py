"""What the solvers share: the :class:`Solution` they return, the :class:`Joint` residual
functions they accept, and the cache of what they compile."""

from __future__ import annotations

import threading
from collections.abc import Callable
from dataclasses import dataclass, field
from typing import Any

import jax
import numpy as np

from ..status import Status

jax.config.update("jax_enable_x64", True)

ResidualFn = Callable[[Any, Any, Any], Any]  # (x (P,), batched args, shared args) -> r (M,)
ProgressFn = Callable[[dict[str, Any]], Any]


@dataclass(frozen=True)
class Joint:
    """A residual function that gives the residuals and their Jacobian from one computation:
    ``fn(x, batched, shared) -> (r (M,), J (M, P))``. Passed as a solver's ``residual_fn``
    (``jac_fn`` is then not used), it is evaluated once per point where a step needs both."""

    fn: Callable[[Any, Any, Any], tuple[Any, Any]]


def pair_fn(residual_fn: ResidualFn | Joint, jac_fn: ResidualFn | None) -> Any:
    """``(x, b, s) -> (r, J)`` of a solver's two functions."""
    if isinstance(residual_fn, Joint):
        return residual_fn.fn
    jac = jac_fn if jac_fn is not None else jax.jacfwd(residual_fn, argnums=0)
    return lambda x, b, s: (residual_fn(x, b, s), jac(x, b, s))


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


_CACHE: dict[tuple, Any] = {}
_CACHE_LOCK = threading.Lock()


def cached(key: tuple, build: Callable[[], Any]) -> Any:
    """The compiled functions for ``key``, built once (thread-safe: the GUI fits in a
    worker thread while tests and the command line fit on the main one)."""
    with _CACHE_LOCK:
        hit = _CACHE.get(key)
    if hit is not None:
        return hit
    out = build()
    with _CACHE_LOCK:
        return _CACHE.setdefault(key, out)


def element(tree: Any, i: int) -> Any:
    return jax.tree.map(lambda a: a[i], tree)
