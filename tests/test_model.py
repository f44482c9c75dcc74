"""The model's behaviour (SPEC section 1): the equations, the extents, edge cases, numerics."""

from __future__ import annotations

import numpy as np
import pytest
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st

from core import model
from core.params import DEFAULTS, PARAM_NAMES


def params(n: int, **over) -> dict[str, np.ndarray]:
    p = {k: np.full(n, float(v)) for k, v in DEFAULTS.items()}
    for k, v in over.items():
        p[k] = np.broadcast_to(np.asarray(v, dtype=float), (n,)).copy()
    return p


def segments(durations):
    edges = np.concatenate([[0.0], np.cumsum(durations)])
    return edges[:-1], edges[1:]


def test_one_segment_gives_its_target_everywhere():
    start, end = np.array([0.1]), np.array([0.4])
    t = np.linspace(-1.0, 2.0, 301)
    for over in ({}, {"q_bw": 1e4, "c_bw": 0.3, "b_fw": 1.0, "p_fw": 8.0, "k_R": 1.0}):
        p = params(1, T=7.25, **over)
        np.testing.assert_allclose(model.evaluate(t, start, end, p), 7.25, rtol=0, atol=1e-12)
        np.testing.assert_allclose(model.evaluate_fast(t, start, end, p), 7.25, atol=1e-12)


def test_equation_2_when_resistance_and_shape_are_off_and_c_is_1():
    rng = np.random.default_rng(3)
    n = 7
    start, end = segments(rng.uniform(0.05, 0.2, n))
    p = params(n, T=rng.uniform(-10, 10, n), a=rng.uniform(0.2, 1, n),
               q_bw=rng.uniform(5, 80, n), q_fw=rng.uniform(5, 80, n),
               k_R=rng.uniform(0, 1, n), b_bw=0.7, p_bw=2.0)
    t = np.linspace(0, end[-1], 200)
    got = model.evaluate(t, start, end, p, resistance=False, shape=False)
    # Cohen & Massaro (1993), written out here independently
    ti = (start + end) / 2
    tau = t[:, None] - ti[None, :]
    d = p["a"] * np.exp(-np.where(tau <= 0, p["q_bw"], p["q_fw"]) * np.abs(tau))
    want = (d * p["T"]).sum(1) / d.sum(1)
    np.testing.assert_allclose(got, want, rtol=1e-12, atol=1e-12)


def test_blocking_neighbour_makes_R_e_minus_6_at_its_target():
    start, end = segments([0.1, 0.08, 0.12])
    p = params(3, k_R=[0.0, 1.0, 0.3], q_fw=[15, 30, 40], c_fw=[1.5, 1, 0.7])
    t_i = (start + end) / 2
    comp = model.components(t_i, start, end, p)
    # D_0 R_0 at t_1 is exp(-6) of D_0 at t_1
    assert comp["h_fw"][0] == pytest.approx(t_i[1] - t_i[0])
    assert comp["RD"][0, 1] == pytest.approx(np.exp(-6) * comp["D"][0, 1], rel=1e-12)
    # the same backwards: segment 2 sees the block at 1
    assert comp["h_bw"][2] == pytest.approx(t_i[2] - t_i[1])
    assert comp["RD"][2, 1] == pytest.approx(np.exp(-6) * comp["D"][2, 1], rel=1e-12)


def _printed_rule(t, k_R, variant):
    """The recursion of section 3.2 as a plain loop, for comparison."""
    n = len(t)
    h = np.full(n, np.inf)
    for i in range(n - 2, -1, -1):
        if k_R[i + 1] == 1:
            h[i] = t[i + 1] - t[i]
        else:
            w = k_R[i + 1] if variant == "printed" else 1 - k_R[i + 1]
            h[i] = (t[i + 1] - t[i]) + (0.0 if w == 0 else w * h[i + 1])
    return h


@pytest.mark.parametrize("variant", ["monotone", "printed"])
def test_extents_follow_the_recursion(variant):
    rng = np.random.default_rng(11)
    for _ in range(20):
        n = int(rng.integers(2, 12))
        t = np.cumsum(rng.uniform(0.03, 0.2, n))
        k = rng.choice([0.0, 1.0, 0.2, 0.5, 0.9], n)
        h_bw, h_fw = model.extents(t, k, variant)
        np.testing.assert_allclose(h_fw, _printed_rule(t, k, variant), rtol=1e-12)
        np.testing.assert_allclose(h_bw[::-1], _printed_rule(-t[::-1], k[::-1], variant),
                                   rtol=1e-12)


def test_monotone_extent_grows_as_k_R_falls_and_is_the_distance_at_1():
    t = np.array([0.0, 0.1, 0.25, 0.4])
    # phoneme 3 blocks, so extents are finite; vary k_R of phoneme 1 (i+1 for i = 0)
    h = [model.extents(t, np.array([0.0, k, 0.0, 1.0]))[1][0] for k in (1.0, 0.8, 0.5, 0.2, 0.0)]
    assert h[0] == pytest.approx(0.1)
    assert all(a < b for a, b in zip(h, h[1:], strict=False))
    # the literal reading gives the same extent at k_R = 0 and 1: the paper's ambiguity
    hp = [model.extents(t, np.array([0.0, k, 0.0, 1.0]), "printed")[1][0] for k in (0.0, 1.0)]
    assert hp[0] == pytest.approx(hp[1]) == pytest.approx(0.1)


def test_extents_are_infinite_past_the_edges():
    t = np.array([0.05, 0.2, 0.3])
    h_bw, h_fw = model.extents(t, np.array([1.0, 0.0, 1.0]))
    assert np.isinf(h_bw[0]) and np.isinf(h_fw[-1])
    # with no blocking phoneme after it, a k_R < 1 chain reaches the end: infinite
    h_bw, h_fw = model.extents(t, np.array([0.0, 0.3, 0.5]))
    assert np.isinf(h_fw).all()


@pytest.mark.parametrize("variant", ["monotone", "printed"])
def test_a_k_R_a_millionth_below_1_blocks_as_1_does(variant):
    """A fit's solver keeps a bounded k_R a millionth of its range inside [0, 1]: a blocking
    phoneme there must still block, or the extents before the utterance's last block (whose
    own forward extent is infinite) jump to infinity and the fitted model is another one."""
    from core.solvers import EDGE

    t = np.array([0.05, 0.2, 0.3, 0.45])
    start, end = segments([0.1, 0.1, 0.15, 0.1, 0.2])
    p = params(5, T=[0.0, 8.0, -2.0, 6.0, 0.0], k_R=[1.0, 0.0, 1.0, 0.3, 1.0])
    near = dict(p, k_R=np.where(p["k_R"] == 1.0, 1.0 - EDGE, p["k_R"]))
    k = np.array([1.0, 0.0, 1.0, 1.0])
    h_at, h_near = model.extents(t, k, variant), model.extents(t, k - EDGE * (k == 1.0), variant)
    np.testing.assert_array_equal(np.isinf(h_at[1]), np.isinf(h_near[1]))
    np.testing.assert_allclose(h_near[1][:-1], h_at[1][:-1], rtol=1e-4)
    times = np.linspace(0.0, end[-1], 200)
    np.testing.assert_allclose(model.evaluate(times, start, end, near, variant),
                               model.evaluate(times, start, end, p, variant), atol=1e-4)


def test_edge_segments_before_first_and_after_last_target():
    start, end = segments([0.2, 0.1, 0.3])
    p = params(3, T=[4.0, -3.0, 6.0], k_R=1.0, b_bw=0.5, b_fw=-0.5, q_bw=40, q_fw=40)
    t = np.array([-5.0, 0.0, end[-1], 50.0])
    f = model.evaluate(t, start, end, p)
    assert np.isfinite(f).all()
    # far outside the utterance the edge targets take over
    assert f[0] == pytest.approx(4.0, abs=1e-9)
    assert f[-1] == pytest.approx(6.0, abs=1e-9)
    # shape is 1 on the open side of the edges (infinite extent)
    comp = model.components(np.array([-1.0, 2.0]), start, end, p)
    assert comp["S"][0, 0] == 1.0 and comp["S"][2, 1] == 1.0


def test_bilabial_with_resistance_reaches_its_closure_at_a_fast_rate():
    # /a b a/ at a fast rate (60 ms phones): lip opening 12 mm in /a/, 0 in /b/
    start, end = segments([0.06, 0.06, 0.06])
    p = params(3, T=[12.0, 0.0, 12.0], k_R=[0.0, 1.0, 0.0], q_bw=20, q_fw=20)
    t_b = np.array([(start[1] + end[1]) / 2])
    with_r = model.evaluate(t_b, start, end, p)[0]
    without_r = model.evaluate(t_b, start, end, p, resistance=False)[0]
    assert abs(with_r - 0.0) <= 0.05 * 12.0
    assert abs(without_r - 0.0) > 0.05 * 12.0


def test_target_stays_inside_its_segment():
    start, end = np.array([0.0, 0.1]), np.array([0.1, 0.3])
    t_i = model.target_times(start, end, np.array([0.5, -0.01]))
    np.testing.assert_allclose(t_i, [0.1, 0.19])


# -- numerics over the SPEC ranges -----------------------------------------------------

N_SEG = 6
_in_range = {
    "T": st.floats(-60, 60),
    "a": st.floats(1e-3, 1.0),
    "q_bw": st.floats(-2, 4).map(lambda e: 10.0**e),
    "q_fw": st.floats(-2, 4).map(lambda e: 10.0**e),
    "c_bw": st.floats(0.3, 4.0),
    "c_fw": st.floats(0.3, 4.0),
    "k_R": st.sampled_from([0.0, 1.0]) | st.floats(0, 1),
    "b_bw": st.floats(-1, 1),
    "b_fw": st.floats(-1, 1),
    "p_bw": st.floats(0.05, 8.0),
    "p_fw": st.floats(0.05, 8.0),
    "dt": st.floats(-0.05, 0.05),
}


@st.composite
def utterances(draw, n=N_SEG):
    durs = draw(st.lists(st.floats(0.005, 0.5), min_size=n, max_size=n))
    start, end = segments(durs)
    p = params(n)
    for name, strat in _in_range.items():
        p[name] = np.array(draw(st.lists(strat, min_size=n, max_size=n)))
    variant = draw(st.sampled_from(["monotone", "printed"]))
    return start, end, p, variant


def _frames(start, end):
    # frames on every target, on the edges, far outside, and in between
    t_i = model.target_times(start, end, np.zeros_like(start))
    return np.sort(np.concatenate([
        np.linspace(start[0] - 3.0, end[-1] + 3.0, 40), t_i, start, end, [-1e3, 1e3],
    ]))


@settings(max_examples=150, deadline=None, suppress_health_check=[HealthCheck.too_slow])
@given(utterances())
def test_trajectory_is_finite_and_fast_path_agrees(utt):
    start, end, p, variant = utt
    t = _frames(start, end)
    f = model.evaluate(t, start, end, p, variant)
    assert np.isfinite(f).all()
    # without the shape factor, F is a weighted mean of the targets
    f1 = model.evaluate(t, start, end, p, variant, shape=False)
    assert np.all((f1 >= p["T"].min() - 1e-9) & (f1 <= p["T"].max() + 1e-9))
    g = model.evaluate_fast(t, start, end, p, variant)
    np.testing.assert_allclose(g, f, rtol=0, atol=1e-9)


def test_fast_path_agrees_on_long_random_utterances():
    rng = np.random.default_rng(5)
    for n, variant in ((40, "monotone"), (400, "printed"), (1500, "monotone")):
        start, end = segments(rng.uniform(0.03, 0.25, n))
        p = params(n, T=rng.uniform(-20, 20, n), a=rng.uniform(0.1, 1, n),
                   q_bw=10 ** rng.uniform(0, 3, n), q_fw=10 ** rng.uniform(0, 3, n),
                   c_bw=rng.uniform(0.3, 4, n), c_fw=rng.uniform(0.3, 4, n),
                   k_R=np.where(rng.random(n) < 0.2, 1.0, rng.uniform(0, 1, n)),
                   b_bw=rng.uniform(-1, 1, n), b_fw=rng.uniform(-1, 1, n),
                   p_bw=rng.uniform(0.1, 8, n), p_fw=rng.uniform(0.1, 8, n),
                   dt=rng.uniform(-0.02, 0.02, n))
        t = np.arange(-0.5, end[-1] + 0.5, 0.01)
        f = model.evaluate(t, start, end, p, variant)
        g = model.evaluate_fast(t, start, end, p, variant)
        assert np.abs(g - f).max() <= 1e-9


def test_fast_path_agrees_when_its_work_is_cut_into_many_small_slices(monkeypatch):
    # the candidate pairs are screened, and the pairs evaluated, in slices of about
    # _CHUNK_PAIRS: slices narrower than one group's window must give the same trajectory
    rng = np.random.default_rng(11)
    n = 300
    start, end = segments(rng.uniform(0.03, 0.25, n))
    p = params(n, T=rng.uniform(-20, 20, n), q_bw=10 ** rng.uniform(0, 3, n),
               q_fw=10 ** rng.uniform(0, 3, n), c_bw=rng.uniform(0.3, 4, n),
               k_R=np.where(rng.random(n) < 0.2, 1.0, rng.uniform(0, 1, n)),
               b_bw=rng.uniform(-1, 1, n), p_fw=rng.uniform(0.1, 8, n))
    t = np.arange(-0.5, end[-1] + 0.5, 0.01)
    whole = model.evaluate_fast(t, start, end, p)
    for chunk in (1, 7, 64):
        monkeypatch.setattr(model, "_CHUNK_PAIRS", chunk)
        np.testing.assert_array_equal(model.evaluate_fast(t, start, end, p), whole)
    assert np.abs(whole - model.evaluate(t, start, end, p)).max() <= 1e-9


def test_fast_path_handles_channels_and_unsorted_frames():
    rng = np.random.default_rng(8)
    n = 30
    start, end = segments(rng.uniform(0.04, 0.2, n))
    p = params(n, k_R=np.where(rng.random(n) < 0.3, 1.0, 0.2))
    p["T"] = rng.uniform(-5, 5, (3, n))  # three channels share the timing
    t = rng.uniform(-0.2, end[-1] + 0.2, 500)
    f = model.evaluate(t, start, end, p)
    g = model.evaluate_fast(t, start, end, p)
    assert f.shape == g.shape == (3, 500)
    assert np.abs(f - g).max() <= 1e-9


# -- jax: same formulas, jit, grad, vmap ---------------------------------------------

jax = pytest.importorskip("jax")
jax.config.update("jax_enable_x64", True)
jnp = jax.numpy


def _loss_fn(variant):
    def loss(vec, start, end, t):
        p = {k: vec[i] for i, k in enumerate(PARAM_NAMES)}
        f = model.evaluate(t, start, end, p, variant, xp=jnp)
        return jnp.sum(f**2), f

    return jax.jit(jax.value_and_grad(loss, has_aux=True))


_GRADS: dict = {}


@settings(max_examples=40, deadline=None, suppress_health_check=[HealthCheck.too_slow])
@given(utterances())
def test_jax_matches_numpy_and_gradients_are_finite(utt):
    start, end, p, variant = utt
    t = np.linspace(start[0] - 1, end[-1] + 1, 64)
    t[5] = model.target_times(start, end, p["dt"])[2]  # exactly on a target: |tau|^c, c < 1
    if variant not in _GRADS:  # one compile per variant, shared by all examples
        _GRADS[variant] = _loss_fn(variant)
    vec = jnp.asarray(np.stack([p[k] for k in PARAM_NAMES]))
    (val, f), grad = _GRADS[variant](vec, jnp.asarray(start), jnp.asarray(end), jnp.asarray(t))
    assert np.isfinite(float(val))
    assert np.isfinite(np.asarray(grad)).all()
    np.testing.assert_allclose(np.asarray(f), model.evaluate(t, start, end, p, variant),
                               rtol=1e-9, atol=1e-9)


def test_jax_and_numpy_agree_and_vmap_batches():
    rng = np.random.default_rng(2)
    n = 9
    start, end = segments(rng.uniform(0.05, 0.2, n))
    t = np.linspace(0, end[-1], 120)
    batch = []
    for _ in range(4):
        batch.append(params(n, T=rng.uniform(-9, 9, n), q_bw=10 ** rng.uniform(0, 3, n),
                            c_fw=rng.uniform(0.3, 4, n), k_R=rng.choice([0, 0.5, 1], n),
                            b_bw=rng.uniform(-1, 1, n), p_bw=rng.uniform(0.1, 8, n)))
    stacked = {k: jnp.asarray(np.stack([b[k] for b in batch])) for k in PARAM_NAMES}
    fn = jax.jit(jax.vmap(lambda q: model.evaluate(t, start, end, q, xp=jnp)))
    got = np.asarray(fn(stacked))
    for i, b in enumerate(batch):
        np.testing.assert_allclose(got[i], model.evaluate(t, start, end, b), atol=1e-12)
