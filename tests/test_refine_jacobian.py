"""The refinement's residuals and Jacobian on several recordings of different lengths.

Recordings are padded to common segment and frame counts so that the compiled functions map
over them; the padding must change nothing, and the hand-assembled Jacobian (per-frame copies
of the parameters, chained through the target times and extents for dt and k_R) must be the
exact derivative of the residuals.
"""

from __future__ import annotations

from pathlib import Path

import jax
import jax.numpy as jnp
import numpy as np
import pytest

from core.labels import REST
from core.refine import (
    RefineOptions,
    batch_arrays,
    prepare_problem,
    problem_functions,
    shared_arrays,
    solver_functions,
)
from core.session import ParamBound, Session

SESSIONS = Path(__file__).resolve().parents[1] / "sessions"
FREE = ("T", "q_bw", "q_fw", "c_bw", "c_fw", "k_R", "dt", "b_bw", "b_fw", "p_fw")


@pytest.fixture(scope="module")
def demo():
    session = Session.load(SESSIONS / "demo.json")
    recs, problems = session.load_recordings()
    assert not problems, problems
    recs = [r for r in recs if r.phones]
    assert len(recs) == 3 and len({len(r.phones) for r in recs}) == 3
    return session, recs


def _bounds(session):
    def bound(ph, ch, name):
        b = session.bound(ph, ch, name)
        free = name in FREE and not (ph == REST and name in ("T", "k_R", "dt"))
        if name in ("b_bw", "b_fw"):
            return ParamBound(-1.0, 1.0, free, 0.5)
        if name == "p_fw":
            return ParamBound(0.5, 4.0, free, 1.0)
        if name == "k_R" and ph != REST:
            return ParamBound(0.0, 0.95, free, 0.5)
        return ParamBound(b.lower, b.upper, free, b.trust)

    return bound


def _functions(problem):
    res, jac = problem_functions(problem.variant, problem.use_shape, problem.kinds)
    return (jax.jit(jax.vmap(res, in_axes=(0, 0, None))),
            jax.jit(jax.vmap(jac, in_axes=(0, 0, None))))


def _inside(problem, seed=0):
    """A point inside the box, away from the seed (so that k_R, b, p are not at rest)."""
    rng = np.random.default_rng(seed)
    u = rng.uniform(0.2, 0.8, problem.g0.shape)
    return np.where(problem.hi > problem.lo, problem.lo + u * (problem.hi - problem.lo),
                    problem.g0)


@pytest.mark.parametrize(("variant", "tie"), [("monotone", "phoneme"), ("printed", "phoneme"),
                                             ("monotone", "shift")])
def test_the_jacobian_is_the_derivative_of_the_residuals(demo, variant, tie):
    session, recs = demo
    preset = session.preset.copy()
    preset.variant = variant
    opts = RefineOptions(channels=["LO", "LW"], tie=tie, tie_level="broad")
    problem = prepare_problem(recs, preset, _bounds(session), opts)
    assert problem.use_shape and {"dt", "k_R", "b_fw", "p_fw"} <= set(problem.kinds)
    if tie == "shift":  # members move together, each off its shared value by its own offset
        shifted = [p for ps in problem.params for p in ps if p.offsets]
        assert any(p.log_scale for p in shifted) and any(p.name == "T" for p in shifted)
        assert np.any(np.asarray(problem.batched.moff) != 0.0)
    res, jac = _functions(problem)
    b, s = batch_arrays(problem, 1), shared_arrays(problem)
    g = jnp.asarray(_inside(problem))
    J = np.asarray(jac(g, b, s))
    res1 = problem_functions(problem.variant, problem.use_shape, problem.kinds)[0]
    J_ad = np.asarray(jax.jit(jax.vmap(jax.jacfwd(res1), in_axes=(0, 0, None)))(g, b, s))
    assert np.all(np.isfinite(J))
    scale = np.max(np.abs(J_ad))
    assert np.max(np.abs(J - J_ad)) <= 1e-9 * scale
    n_rows = sum(len(r.times[::k]) for r, k in zip(recs, _steps(recs, opts), strict=True))
    assert problem.rows.size == n_rows  # the frames that exist; the others are zero rows
    padded = sum(t.size for t in problem.shared.times)
    assert J.shape[1] == padded + problem.n_params
    others = np.setdiff1d(np.arange(padded), problem.rows)
    assert np.all(J[:, others] == 0.0)


def _steps(recs, opts):
    out = []
    for r in recs:
        out.append(max(1, int(np.floor(r.rate / opts.max_rate_hz + 1e-9))))
    return out


def test_padding_the_recordings_changes_no_residual(demo):
    session, recs = demo
    bounds = _bounds(session)
    opts = RefineOptions(channels=["LO"], adapt_offset=False,  # the raw residuals
                         min_tokens=1)  # every phoneme its own values, alone or not
    joint = prepare_problem(recs, session.preset, bounds, opts)
    res, _ = _functions(joint)
    b, s = batch_arrays(joint, 1), shared_arrays(joint)
    r_joint = np.asarray(res(jnp.asarray(joint.g0), b, s))[0]
    r_joint = r_joint[joint.rows] / joint.batched.wdata[0]
    offset = 0
    for rec in recs:
        alone = prepare_problem([rec], session.preset, bounds, opts)
        res1, _ = _functions(alone)
        b1, s1 = batch_arrays(alone, 1), shared_arrays(alone)
        r1 = np.asarray(res1(jnp.asarray(alone.g0), b1, s1))[0]
        r1 = r1[alone.rows] / alone.batched.wdata[0]
        # the joint problem's seed is the same preset: compare on the same parameter values
        np.testing.assert_allclose(r_joint[offset: offset + r1.size], r1, rtol=0, atol=1e-12)
        offset += r1.size
    assert offset == r_joint.size


@pytest.mark.parametrize("adapt", [True, False])
def test_the_solvers_square_root_form_gives_the_per_frame_sums(demo, adapt):
    """What the solvers are given, (c, A) of 2 P + 1 rows, has the cost, gradient and
    Gauss-Newton matrix of the per-frame residuals and Jacobian, offsets projected out or
    not, at a point away from the seed with every kind free."""
    session, recs = demo
    opts = RefineOptions(channels=["LO", "LW"], tie="shift", tie_level="broad",
                         adapt_offset=adapt)
    problem = prepare_problem(recs, session.preset, _bounds(session), opts)
    assert {"dt", "k_R", "b_fw", "p_fw"} <= set(problem.kinds)
    res, jac = _functions(problem)
    pair = jax.jit(jax.vmap(solver_functions(problem.variant, problem.use_shape,
                                             problem.kinds).fn, in_axes=(0, 0, None)))
    b, s = batch_arrays(problem, 1), shared_arrays(problem)
    g = jnp.asarray(_inside(problem, seed=3))
    r, J = np.asarray(res(g, b, s)), np.asarray(jac(g, b, s))
    c, A = (np.asarray(a) for a in pair(g, b, s))
    P = problem.n_params
    assert c.shape[1] == 2 * P + 1 and A.shape[1:] == (2 * P + 1, P)
    for ch in range(len(problem.channels)):
        jtj = J[ch].T @ J[ch]
        assert np.isclose(c[ch] @ c[ch], r[ch] @ r[ch], rtol=1e-10)
        assert np.allclose(A[ch].T @ c[ch], J[ch].T @ r[ch], rtol=1e-8,
                           atol=1e-9 * np.abs(J[ch].T @ r[ch]).max())
        assert np.allclose(A[ch].T @ A[ch], jtj, rtol=1e-8, atol=1e-9 * np.abs(jtj).max())
        # the prior's rows are the same rows in both forms
        assert np.array_equal(c[ch, -P:], r[ch, -P:])
