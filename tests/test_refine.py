"""The guarded refinement: guards, statuses, exact recovery on synthetic data, real accuracy."""

from __future__ import annotations

import math
import threading
from dataclasses import replace

import numpy as np
import pytest

from core import metrics, synthesis
from core.params import PARAM_NAMES
from core.refine import RefineOptions, prepare_problem, refine
from core.session import ParamBound, Session, default_bound
from core.solvers import LevenbergMarquardt, Status, TrustRegionReflective


def _within(result, session_or_fn):
    bound = session_or_fn.bound if isinstance(session_or_fn, Session) else session_or_fn
    for k in result.free:
        b = bound(*k)
        v = result.proposal.get(*k)
        assert b.lower <= v <= b.upper, (k, v, b)


def _fixed_unchanged(result):
    free = set(result.free)
    for ph, chs in result.proposal.phonemes.items():
        for ch in chs:
            for n in PARAM_NAMES:
                if (ph, ch, n) not in free:
                    assert result.proposal.get(ph, ch, n) == result.seed.get(ph, ch, n)
    for ph, chs in result.seed.phonemes.items():
        for ch in chs:
            for n in PARAM_NAMES:
                if (ph, ch, n) not in free:
                    assert result.proposal.get(ph, ch, n) == result.seed.get(ph, ch, n)


# -- the real sentence ---------------------------------------------------------------------------

@pytest.fixture(scope="session")
def hprc_fit(hprc_session, hprc_recording):
    seed_json = hprc_session.preset.to_json()
    options = RefineOptions.from_settings(hprc_session.settings, ["LO"])
    result = refine([hprc_recording], hprc_session.preset, hprc_session, options)
    assert hprc_session.preset.to_json() == seed_json  # the input is never mutated
    return result


def test_hprc_lip_opening_reaches_the_papers_accuracy(hprc_fit):
    name = "F01_B01_S01_R01_N.mat"
    before, after = hprc_fit.before[name]["LO"], hprc_fit.after[name]["LO"]
    assert hprc_fit.ok, hprc_fit.message
    assert before.mae_mm > 1.0
    assert after.mae_mm <= 0.3
    assert after.rmse_mm < before.rmse_mm and after.n == before.n == 262


def test_the_fit_respects_bounds_trust_boxes_and_fixed_parameters(hprc_fit, hprc_session):
    _within(hprc_fit, hprc_session)
    _fixed_unchanged(hprc_fit)
    for k in hprc_fit.free:  # the trust box around the seed
        lo, hi = hprc_fit.seed.get(*k), hprc_fit.proposal.get(*k)
        b = hprc_session.bound(*k)
        if k.name in ("q_bw", "q_fw"):
            assert hi / lo <= 10.0 * (1 + 1e-9) and lo / hi <= 10.0 * (1 + 1e-9)
        elif k.name == "T":
            assert abs(hi - lo) <= 15.0 + 1e-9
        assert b.free
    assert all(k in hprc_fit.free for k in hprc_fit.at_bound + hprc_fit.unmoved)


def test_the_result_reports_what_users_ask_for(hprc_fit):
    r = hprc_fit
    assert r.n_evals > 0 and r.elapsed_s > 0 and r.status in ("converged", "max_iter")
    assert set(r.bound_side) == set(r.at_bound)
    assert set(r.bound_side.values()) <= {"lower", "upper", "trust_lower", "trust_upper"}
    finite = [v for v in r.stderr.values() if math.isfinite(v)]
    assert len(finite) > len(r.free) // 2
    for a, b, c in r.correlations:
        assert abs(c) >= 0.9 and a in r.free and b in r.free
    entry = r.history_entry()
    assert entry.accepted is None and entry.random_seed == r.random_seed
    assert entry.proposal == r.proposal.to_json() and entry.seed == r.seed.to_json()
    s = Session.new()
    s.record(entry)
    assert Session.from_json(s.to_json()).history == s.history


def test_cancel_from_another_thread_stops_the_fit(hprc_session, hprc_recording):
    cancel = threading.Event()
    calls = []

    def progress(info):
        calls.append(info)
        if len(calls) == 2:
            threading.Thread(target=cancel.set).start()
            threading.Event().wait(0.05)

    result = refine([hprc_recording], hprc_session.preset, hprc_session,
                    RefineOptions.from_settings(hprc_session.settings, ["LO"]),
                    progress=progress, cancel=cancel)
    assert result.status == "cancelled"
    assert len(calls) < 10
    _within(result, hprc_session)
    _fixed_unchanged(result)


def test_a_non_finite_cost_aborts_and_keeps_the_seed(hprc_session, hprc_recording):
    lo = hprc_recording.channels["LO"].copy()
    lo[100] = np.inf  # NaN would be a missing sample; an infinity is bad data
    rec = replace(hprc_recording, channels={**hprc_recording.channels, "LO": lo})
    result = refine([rec], hprc_session.preset, hprc_session,
                    RefineOptions.from_settings(hprc_session.settings, ["LO"]))
    assert result.status == "non_finite"
    assert result.proposal.to_json() == hprc_session.preset.to_json()
    assert not result.ok


def test_missing_samples_are_left_out(hprc_session, hprc_recording):
    lo = hprc_recording.channels["LO"].copy()
    lo[50:60] = np.nan
    rec = replace(hprc_recording, channels={**hprc_recording.channels, "LO": lo})
    problem = prepare_problem([rec], hprc_session.preset, hprc_session,
                              RefineOptions(channels=["LO"]))
    assert problem.n_data[0] == 252
    errs = metrics.recording_errors(hprc_session.preset, rec, ["LO"])
    assert errs["LO"].n == 252


def test_bad_options_are_refused():
    with pytest.raises(ValueError):
        RefineOptions(backend="nope").check()
    with pytest.raises(ValueError):
        RefineOptions(channels=["XX"]).check()
    with pytest.raises(ValueError):
        RefineOptions(reg_lambda=-1).check()


# -- synthetic data (exact recovery) ---------------------------------------------------------

TRUE_CHANGES = {("UW", "q_bw"): 30.0, ("UW", "c_fw"): 1.4, ("AA", "q_fw"): 12.0,
                ("AA", "c_bw"): 0.8}
FREE_SHAPE = {"UW": ("q_bw", "q_fw", "c_bw", "c_fw"), "AA": ("q_bw", "q_fw", "c_bw", "c_fw")}


def _synthetic_bounds(ph, ch, n):
    d = default_bound(ph, ch, n)
    free = (n == "T" and ph != "#") or n in FREE_SHAPE.get(ph, ())
    return ParamBound(d.lower, d.upper, free, None)


@pytest.fixture(scope="session")
def synthetic(demo_preset, hprc_recording):
    """Noise-free LO made by the model itself on the HPRC segmentation, and a seed off it."""
    truth = demo_preset.copy()
    for (ph, n), v in TRUE_CHANGES.items():
        truth.set(ph, "LO", n, v)
    for ph in truth.phonemes:
        if ph != "#":
            truth.set(ph, "LO", "T", truth.get(ph, "LO", "T") + 0.5)
    rec = hprc_recording
    f = synthesis.trajectory(truth, rec.phones, rec.times, "LO",
                             speech_rate=metrics.recording_rate(rec, truth))
    synth = replace(rec, channels={"LO": f + 25.0}, rest_override={"LO": 25.0})
    seed = demo_preset.copy()
    return truth, seed, synth


SOLVERS = [LevenbergMarquardt(), TrustRegionReflective()]


@pytest.mark.parametrize("solver", SOLVERS, ids=lambda s: type(s).__name__)
def test_synthetic_exact_parameter_recovery(synthetic, solver):
    truth, seed, rec = synthetic
    options = RefineOptions(channels=["LO"], min_tokens=1, max_iter=300, ftol=1e-15)
    result = refine([rec], seed, _synthetic_bounds, options, solver=solver)
    assert result.backend == solver.backend and result.ok
    assert result.after[rec.path.name]["LO"].rmse_mm < 1e-6
    for k in result.free:
        assert result.proposal.get(*k) == pytest.approx(truth.get(*k), rel=1e-5, abs=1e-6), k
    _fixed_unchanged(result)


def test_bounds_hold_when_the_truth_lies_outside_them(synthetic):
    truth, seed, rec = synthetic

    def tight(ph, ch, n):
        b = _synthetic_bounds(ph, ch, n)
        if (ph, n) == ("UW", "q_bw"):
            return ParamBound(b.lower, 22.0, b.free, None)  # truth is 30
        return b

    result = refine([rec], seed, tight,
                    RefineOptions(channels=["LO"], min_tokens=1, max_iter=100))
    assert result.proposal.get("UW", "LO", "q_bw") <= 22.0
    assert ("UW", "LO", "q_bw") in result.at_bound
    assert result.bound_side[("UW", "LO", "q_bw")] == "upper"
    _within(result, tight)
    _fixed_unchanged(result)


def test_regularisation_keeps_the_proposal_nearer_the_seed(synthetic):
    truth, seed, rec = synthetic

    def moved(result):
        return sum(abs(math.log(result.proposal.get(*k) / result.seed.get(*k)))
                   if k.name.startswith("q") else abs(result.proposal.get(*k) - result.seed.get(*k))
                   for k in result.free)

    free = refine([rec], seed, _synthetic_bounds,
                  RefineOptions(channels=["LO"], min_tokens=1, max_iter=100))
    # the prior is worth 10^4 frames per trust half-width against 262 frames at 0.5 mm
    held = refine([rec], seed, _synthetic_bounds,
                  RefineOptions(channels=["LO"], min_tokens=1, max_iter=100, reg_lambda=1e4,
                                noise_mm=0.5))
    assert moved(held) < 0.8 * moved(free)
    assert held.after[rec.path.name]["LO"].rmse_mm > free.after[rec.path.name]["LO"].rmse_mm


def test_multi_start_is_reproducible_from_its_random_seed(synthetic):
    truth, seed, rec = synthetic
    opts = RefineOptions(channels=["LO"], min_tokens=1, max_iter=40, n_starts=3, random_seed=7)
    a = refine([rec], seed, _synthetic_bounds, opts)
    b = refine([rec], seed, _synthetic_bounds, opts)
    assert a.random_seed == 7 and a.history_entry().random_seed == 7
    assert a.proposal.phonemes == b.proposal.phonemes
    assert len(a.per_channel["LO"]["start_costs"]) == 3
    assert a.per_channel["LO"]["cost"] == min(a.per_channel["LO"]["start_costs"])


def test_the_time_cap_stops_the_fit(synthetic):
    truth, seed, rec = synthetic
    result = refine([rec], seed, _synthetic_bounds,
                    RefineOptions(channels=["LO"], min_tokens=1, max_iter=100, max_time_s=1e-3))
    assert result.status == "time" and result.ok
    _within(result, _synthetic_bounds)
    _fixed_unchanged(result)


def test_options_round_trip_through_json_and_refuse_bad_fields():
    opts = RefineOptions(channels=["LO", "LW"], backend="scipy", n_starts=4, random_seed=3,
                         trust={"T": 5.0}, max_time_s=None)
    assert RefineOptions.from_json(opts.to_json()) == opts
    assert RefineOptions.from_json({}) == RefineOptions()
    bad = {"n_starts": 0, "random_seed": -1, "trust_scale": 11.0, "max_iter": 100_001,
           "reg_lambda": math.inf, "max_time_s": True, "t_first": 1, "backend": "nope",
           "channels": ["XX"], "trust": {"T": -1.0}, "unknown": 1, "tie": "word",
           "tie_level": "phoneme"}
    for name, value in bad.items():
        with pytest.raises(ValueError, match=name if name != "channels" else "XX"):
            RefineOptions.from_json({name: value})
    with pytest.raises(ValueError, match="n_starts"):
        RefineOptions.from_json({"n_starts": 2.0})  # an integer, not a float


def test_a_failed_fit_is_not_usable_and_keeps_its_status_string(hprc_session, hprc_recording):
    def fixed(ph, ch, n):
        return ParamBound(-1.0, 1.0, False, None)

    result = refine([hprc_recording], hprc_session.preset, fixed, RefineOptions())
    assert result.status is Status.FAILED and not result.status.usable and not result.ok
    assert result.history_entry().status == "failed"
    assert [s for s in Status if s.usable] == [Status.CONVERGED, Status.MAX_ITER, Status.TIME,
                                                Status.CANCELLED]
