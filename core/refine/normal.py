"""The refinement's least-squares problem in square-root form: what a Gauss-Newton solver
needs of the residuals, added up over the recordings instead of stored frame by frame.

A Levenberg-Marquardt or trust-region step uses the residuals ``r`` (one per frame) and their
Jacobian ``J`` only through three sums: the cost ``r.r``, the gradient ``J^T r`` and the
Gauss-Newton matrix ``J^T J``. These are added up recording by recording
(:func:`summed_over_recordings`), so that no array of the corpus's size is ever held, and
then written as a short residual vector ``c`` with a matrix ``A`` that give the same three
sums (:func:`square_root_form`, the "square-root information" form of sequential least
squares): with ``J^T J = V L V^T``,

    A = L^(1/2) V^T,   c = [L^(-1/2) V^T J^T r,  sqrt(r.r - |L^(-1/2) V^T J^T r|^2)],

so ``A^T A = J^T J``, ``A^T c = J^T r`` and ``c.c = r.r`` at every point: a solver given
``(c, A)`` takes exactly the steps it would take given ``(r, J)``. The speakers' offsets,
which the per-frame form projects out of the residuals (:func:`.functions._project`), are
taken out of the sums in closed form (:func:`without_offsets`).
"""

from __future__ import annotations

from typing import Any

import jax
import jax.numpy as jnp

jax.config.update("jax_enable_x64", True)

#: eigenvalues of J^T J below this fraction of the largest are directions the data do not
#: determine: they get no row of ``A`` (their share of the cost stays in the last entry)
RCOND = 1e-13


def summed_over_recordings(fn: Any, group: int, n_params: int, *args: Any
                           ) -> tuple[Any, ...]:
    """The three sums over recordings (the leading axis of ``args``), and what
    :func:`without_offsets` needs of each. ``fn`` gives a recording's weighted residuals
    (N,), their Jacobian rows (N, P) and its frames' mask (N,); the recordings are taken
    ``group`` at a time (a divisor of their number), each group's rows in one product;
    ``n_params``: P.
    Returns ``(J^T J, J^T r, r.r, col, res, n)``: ``col`` (R, P) each recording's Jacobian
    rows summed, ``res`` (R,) its residuals summed, ``n`` (R,) its frames."""
    R = args[0].shape[0]
    group = max(d for d in range(1, max(min(group, R), 1) + 1) if R % d == 0)
    chunks = jax.tree.map(lambda a: a.reshape((R // group, group) + a.shape[1:]), args)

    def body(total, chunk):
        x, J, m = jax.vmap(fn)(*chunk)  # (g, N), (g, N, P), (g, N)
        rows, xs = J.reshape(-1, J.shape[-1]), x.reshape(-1)
        jtj, jtr, rr = total
        total = (jtj + rows.T @ rows, jtr + rows.T @ xs, rr + xs @ xs)
        return total, (J.sum(axis=1), x.sum(axis=1), m.sum(axis=1))

    P = n_params
    dtype = args[0].dtype
    zero = (jnp.zeros((P, P), dtype), jnp.zeros((P,), dtype), jnp.zeros((), dtype))
    (jtj, jtr, rr), per = jax.lax.scan(body, zero, chunks)
    col, res, n = (a.reshape((R,) + a.shape[2:]) for a in per)
    return jtj, jtr, rr, col, res, n


def without_offsets(jtj: Any, jtr: Any, rr: Any, speaker: Any, col: Any, res: Any, n: Any,
                    adapt: Any) -> tuple[Any, Any, Any]:
    """The three sums with each speaker's offset fitted in closed form (where ``adapt`` is
    1): the residuals less their speaker's mean over its frames, plus the mean over all
    frames (the offsets average to zero over the frames, as in the per-frame form). That is
    a projection ``Q`` of the residuals and of the Jacobian's columns onto the speakers'
    deviations from the overall mean, so ``r^T Q r`` and the like need only each speaker's
    sums: ``col`` (R, P) each recording's Jacobian rows summed over its frames, ``res`` (R,)
    its residuals summed, ``n`` (R,) its frames; ``speaker`` (R, S) one-hot."""
    n_s = speaker.T @ n  # (S,)
    t_s = speaker.T @ res
    T_s = speaker.T @ col  # (S, P)
    inv = jnp.where(n_s > 0, 1.0 / jnp.where(n_s > 0, n_s, 1.0), 0.0)
    n_all = jnp.maximum(n_s.sum(), 1.0)
    t, T = t_s.sum(), T_s.sum(axis=0)
    jtj = jtj - adapt * ((T_s * inv[:, None]).T @ T_s - jnp.outer(T, T) / n_all)
    jtr = jtr - adapt * (T_s.T @ (inv * t_s) - T * t / n_all)
    rr = rr - adapt * (inv @ (t_s * t_s) - t * t / n_all)
    return jtj, jtr, rr


def square_root_form(jtj: Any, jtr: Any, rr: Any) -> tuple[Any, Any]:
    """``(c, A)``, (P + 1,) and (P + 1, P), with ``A^T A = jtj``, ``A^T c = jtr`` and
    ``c.c = rr`` (see the module docstring)."""
    lam, V = jnp.linalg.eigh(jtj)
    keep = lam > RCOND * jnp.maximum(jnp.max(lam), 0.0)
    root = jnp.sqrt(jnp.where(keep, lam, 0.0))
    top = jnp.where(keep, (V.T @ jtr) / jnp.where(keep, root, 1.0), 0.0)
    last = jnp.sqrt(jnp.maximum(rr - top @ top, 0.0))
    c = jnp.concatenate([top, last[None]])
    A = jnp.concatenate([root[:, None] * V.T, jnp.zeros((1, jtj.shape[0]), jtj.dtype)])
    return c, A
