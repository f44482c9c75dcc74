"""Fits judged on what they were not fitted on: roles, fit spans, speaker offsets, tied classes,
model selection, and the schema that carries them."""

from __future__ import annotations

import json
from dataclasses import replace

import numpy as np
import pytest

from core import metrics, report, synthesis
from core.options import RefineOptions
from core.phonemes import tie_key
from core.refine import prepare_problem, refine
from core.selection import DOMINANCE, MIN_GROUPS, TARGETS, Candidate, select
from core.session import HELD_OUT, SCHEMA_VERSION, VALIDATE, Session, fit_and_validation
from tests.paths import HPRC_SESSION, SESSIONS
from tests.recordings import tiled_recording

LO = ["LO"]


@pytest.fixture(scope="module")
def hprc_halves(hprc_session):
    """The HPRC session with its sentence split: the first half fitted, the second held out."""
    session = Session.load(HPRC_SESSION)
    pairs, problems = session.load_all()
    assert not problems and len(pairs) == 1
    ref, rec = pairs[0]
    mid = float(rec.times[0] + rec.times[-1]) / 2
    ref.fit_span = (float(rec.times[0]), mid)
    fit, val = fit_and_validation(pairs)
    return session, fit, val, mid


def test_a_fit_span_splits_a_recording_into_fit_and_held_out_frames(hprc_halves):
    _, fit, val, mid = hprc_halves
    (fname, frec), (vname, vrec) = fit[0], val[0]
    assert vname == HELD_OUT.format(fname)
    t = frec.times
    lo_fit, lo_val = frec.channels["LO"], vrec.channels["LO"]
    assert np.all(np.isnan(lo_fit[t >= mid])) and np.isfinite(lo_fit[t < mid]).all()
    assert np.all(np.isnan(lo_val[t < mid])) and np.isfinite(lo_val[t >= mid]).all()
    assert frec.rest == vrec.rest  # both parts against the whole recording's rest
    assert len(frec.phones) == len(vrec.phones)  # every label stays: the model needs them


@pytest.fixture(scope="module")
def plain_fit(hprc_halves):
    """The plain refinement (per phoneme, lambda = 0, the session's free parameters)."""
    session, fit, val, _ = hprc_halves
    options = replace(RefineOptions.from_settings(session.settings, LO), reg_lambda=0.0,
                      guard_validation=False)
    return refine([r for _, r in fit], session.preset, session, options,
                  names=[n for n, _ in fit], validation=val)


def test_split_half_validation_catches_an_overfit_fit(plain_fit):
    name = next(iter(plain_fit.before))
    fit_b, fit_a = plain_fit.before[name]["LO"], plain_fit.after[name]["LO"]
    vname = HELD_OUT.format(name)
    val_b, val_a = plain_fit.validation_before[vname]["LO"], plain_fit.validation_after[vname]["LO"]
    assert fit_a.rmse_mm < 0.5 * fit_b.rmse_mm  # the fitted half: far better
    assert val_a.rmse_mm > val_b.rmse_mm  # the half it did not see: worse
    verdicts = report.overfit_verdicts(plain_fit)
    assert len(verdicts) == 1 and verdicts[0].startswith("LO overfits: validation RMSE")
    assert f"{val_b.rmse_mm:.2f} → {val_a.rmse_mm:.2f} mm" in verdicts[0]
    rows = [r for r in report.error_rows(plain_fit) if r.part == report.VALIDATION_PART]
    assert rows and rows[0].worse
    # the history keeps the validation figures, and the report reads them back
    entry = plain_fit.history_entry()
    assert report.overfit_verdicts(entry) == verdicts


def test_the_validation_guard_keeps_the_seed_where_the_fit_overfits(hprc_halves, plain_fit):
    session, fit, val, _ = hprc_halves
    options = replace(RefineOptions.from_settings(session.settings, LO), reg_lambda=0.0)
    guarded = refine([r for _, r in fit], session.preset, session, options,
                     names=[n for n, _ in fit], validation=val)
    assert set(guarded.kept_seed) == {"LO"}
    seed_val, fit_val = guarded.kept_seed["LO"]
    assert fit_val > seed_val
    for k in guarded.free:
        assert guarded.proposal.get(*k) == session.preset.get(*k)
    assert report.overfit_verdicts(guarded) == [
        f"LO overfits: validation RMSE {seed_val:.2f} → {fit_val:.2f} mm; kept at the seed"]
    assert report.overfit_verdicts(guarded.history_entry()) == report.overfit_verdicts(guarded)
    # taken back, its parameters are not listed as ones that "did not move" (the verdict
    # says what happened to them)
    assert not [k for k in guarded.unmoved if k[1] == "LO"]
    assert not [w for w in report.warning_rows(guarded) if w.what == "did not move"
                and "/LO/" in f"/{w.parameter}/"]


def test_model_selection_on_too_few_utterances_says_so_and_keeps_the_seed(hprc_halves):
    """One fit utterance: too few for cross-validation to choose from. The selection says
    so, keeps the seed, and still reports the tokens and what validation finds."""
    session, fit, val, _ = hprc_halves
    options = RefineOptions.from_settings(session.settings, LO)
    grid = [Candidate(1e4, "phoneme", TARGETS), Candidate(0.0, "phoneme", DOMINANCE)]
    result = select(session, fit, val, options, grid=grid)
    assert result.ok and result.selection["method"] == "none"
    why = result.selection["why"]
    assert why.startswith("1 fit utterance: too few") and f"at least {MIN_GROUPS}" in why
    assert result.proposal.phonemes == session.preset.phonemes
    st = result.statistics["LO"]
    assert st["cv_rmse_mm"] is None and st["cv"] == why and st["chosen"] == "seed"
    rec = fit[0][1]  # the first half: a token is a phone with data in it
    heard = [s for s in rec.phones if np.isfinite(rec.channels["LO"][rec.frames_in(s)]).any()]
    assert 0 < sum(st["tokens"].values()) == len(heard) < len(rec.phones)
    assert result.validation_after == result.validation_before
    text = report.fit_report(result)
    assert why in text and "expected error on new speech: unknown" in text


def test_tied_classes_share_one_value_and_pass_it_to_the_class_mates(hprc_session,
                                                                     hprc_recording):
    options = replace(RefineOptions.from_settings(hprc_session.settings, LO), tie="class",
                      tie_level="place", max_iter=5)
    problem = prepare_problem([hprc_recording], hprc_session.preset, hprc_session, options)
    groups = {}
    for p in problem.params[0]:
        if p.name == "T":
            for ph in p.phonemes:
                groups[ph] = p.key
    # the bilabials of the sentence (B, P, M) share one target; Z, which the preset has and
    # the sentence has not, follows its class mates S, D, N, L
    assert tie_key("B", "place") == tie_key("P", "place") == tie_key("M", "place")
    assert groups["B"] == groups["P"] == groups["M"]
    assert tie_key("Z", "place") == tie_key("S", "place") and groups["Z"] == groups["S"]
    result = refine([hprc_recording], hprc_session.preset, hprc_session, options,
                    problem=problem)
    assert result.ok
    t = {ph: result.proposal.get(ph, "LO", "T") for ph in ("B", "P", "M", "S", "Z")}
    assert t["B"] == t["P"] == t["M"] and t["S"] == t["Z"]
    assert t["Z"] != hprc_session.preset.get("Z", "LO", "T")


def test_a_class_shift_moves_the_members_together_and_keeps_their_differences(
        hprc_session, hprc_recording):
    seed = hprc_session.preset
    options = replace(RefineOptions.from_settings(hprc_session.settings, LO), tie="shift",
                      tie_level="place", max_iter=5)
    problem = prepare_problem([hprc_recording], seed, hprc_session, options)
    result = refine([hprc_recording], seed, hprc_session, options, problem=problem)
    (name,) = result.before
    assert result.ok and result.after[name]["LO"].rmse_mm < result.before[name]["LO"].rmse_mm
    moved = 0
    for p in problem.params[0]:
        members = p.phonemes
        if len(members) < 2:
            continue
        old = np.array([seed.get(ph, "LO", p.name) for ph in members])
        new = np.array([result.proposal.get(ph, "LO", p.name) for ph in members])
        if p.name == "T":  # one shift in mm: differences kept (IH 2, IY 1, EH 4 ...)
            np.testing.assert_allclose(new - old, (new - old)[0], atol=1e-9)
        elif p.log_scale:  # one factor for a rate
            np.testing.assert_allclose(new / old, (new / old)[0], rtol=1e-9)
        moved += bool(np.any(new != old))
    assert moved
    # Z is not in the sentence: it moves with its class mate S
    t = {ph: result.proposal.get(ph, "LO", "T") - seed.get(ph, "LO", "T") for ph in ("S", "Z")}
    assert t["S"] != 0 and t["Z"] == pytest.approx(t["S"], abs=1e-9)


def test_a_class_shift_at_its_trust_edge_is_reported_and_an_unmoved_one_keeps_the_seed(
        hprc_session, hprc_recording):
    seed = hprc_session.preset

    def bound(trust):
        def at(ph, ch, name):
            b = hprc_session.bound(ph, ch, name)
            return replace(b, free=b.free and name == "T", trust=trust if name == "T" else
                           b.trust)
        return at

    options = replace(RefineOptions.from_settings(hprc_session.settings, LO), tie="shift",
                      tie_level="broad", max_iter=200)
    # a trust box of 0.01 mm: the shifts the data ask for end on its edges
    problem = prepare_problem([hprc_recording], seed, bound(0.01), options)
    result = refine([hprc_recording], seed, bound(0.01), options, problem=problem)
    shifts = [p for p in problem.params[0] if p.offsets and p.offsets[0] != 0.0]
    assert shifts
    edged = [p.key for p in shifts if result.bound_side.get(p.key, "").startswith("trust")]
    assert edged, result.bound_side
    # pulled hard towards the seed, nothing moves: every member keeps its exact seed value
    still = replace(options, reg_lambda=1e12)
    result = refine([hprc_recording], seed, bound(None), still)
    for p in problem.params[0]:
        for ph in p.phonemes:
            assert result.proposal.get(ph, "LO", "T") == seed.get(ph, "LO", "T"), ph


def test_class_mates_heard_only_where_a_channel_is_missing_follow_their_class(
        hprc_session, hprc_recording):
    from core.loaders import load_recording
    from tests.paths import EMU

    seed = hprc_session.preset
    emu = load_recording(EMU, label_map=seed.label_map)
    emu = replace(emu, channels={c: v for c, v in emu.channels.items() if c != "LO"})
    lm = seed.label_map
    heard = {lm(s.label) for s in hprc_recording.phones}
    only_emu = {lm(s.label) for s in emu.phones} - heard
    mates = {ph: [m for m in heard if tie_key(m, "narrow") == tie_key(ph, "narrow")]
             for ph in only_emu if ph in seed.phonemes}
    mates = {ph: m for ph, m in mates.items() if m}
    assert mates  # e.g. a vowel of the German sentence with an English class mate
    options = replace(RefineOptions.from_settings(hprc_session.settings, LO), tie="class",
                      max_iter=5, adapt_offset=False)
    result = refine([hprc_recording, emu], seed, hprc_session, options)
    assert result.ok
    for ph, ms in mates.items():
        assert result.proposal.get(ph, "LO", "T") == result.proposal.get(ms[0], "LO", "T"), ph


def test_speaker_offsets_are_fitted_with_the_phonemes_synthetic(hprc_session, hprc_recording):
    """SYNTHETIC: two copies of the HPRC sentence whose lip opening is the seed's model plus
    a known offset each (+2 and -3 mm). The speaker-adaptive fit's offsets average to zero
    over the frames (+2.5 and -2.5): their common level, -0.5 mm, is the phonemes' to fit,
    and every target (the rest's too, free in this session) takes it; nothing else moves."""
    seed = hprc_session.preset
    rec = hprc_recording
    rate = metrics.recording_rate(rec, seed)
    f = synthesis.trajectory(seed, rec.phones, rec.times, "LO", speech_rate=rate)
    recs = []
    for off in (2.0, -3.0):
        chans = dict(rec.channels)
        chans["LO"] = rec.rest["LO"] + f + off
        recs.append(replace(rec, channels=chans, rest_override=dict(rec.rest)))
    options = replace(RefineOptions.from_settings(hprc_session.settings, LO),
                      adapt_offset=True, max_iter=30, reg_lambda=0.0)
    result = refine(recs, seed, hprc_session, options, names=["plus", "minus"])
    assert result.ok
    assert result.offsets["plus"]["LO"] == pytest.approx(2.5, abs=1e-5)
    assert result.offsets["minus"]["LO"] == pytest.approx(-2.5, abs=1e-5)
    for k in result.free:
        moved = result.proposal.get(*k) - seed.get(*k)
        assert moved == pytest.approx(-0.5 if k.name == "T" else 0.0, abs=1e-4), k
    assert result.after["plus"]["LO"].adapted.rmse_mm < 1e-4


def test_recordings_of_one_speaker_share_one_offset(hprc_session, hprc_recording):
    """SYNTHETIC: four copies of the HPRC sentence, two readings each of two speakers, the
    model plus +2 mm for speaker A and -2 mm for B: with the speakers named, each speaker
    has one offset (+2, -2), the same on both of their recordings, and the targets stay."""
    seed = hprc_session.preset
    rec = hprc_recording
    f = synthesis.trajectory(seed, rec.phones, rec.times, "LO",
                             speech_rate=metrics.recording_rate(rec, seed))
    recs, names = [], ["A1", "A2", "B1", "B2"]
    for off in (2.0, 2.0, -2.0, -2.0):
        chans = dict(rec.channels)
        chans["LO"] = rec.rest["LO"] + f + off
        recs.append(replace(rec, channels=chans, rest_override=dict(rec.rest)))
    speakers = {"A1": "A", "A2": "A", "B1": "B", "B2": "B"}
    options = replace(RefineOptions.from_settings(hprc_session.settings, LO), max_iter=20)
    problem = prepare_problem(recs, seed, hprc_session, options, names,
                              speakers=[speakers[n] for n in names])
    assert problem.shared.speaker[0].shape == (4, 2) and problem.batched.adapt[0] == 1.0
    result = refine(recs, seed, hprc_session, options, names=names, speakers=speakers)
    assert result.ok
    for n in names:
        assert result.offsets[n]["LO"] == pytest.approx(2.0 if n[0] == "A" else -2.0,
                                                        abs=1e-5)
    assert max(abs(result.proposal.get(*k) - seed.get(*k)) for k in result.free) < 1e-4
    assert set(result.proposal.speakers) == {"A", "B"}
    assert result.proposal.speakers["A"]["LO"].offset_mm == pytest.approx(2.0, abs=1e-3)


def test_a_schema_1_session_opens_with_ids_roles_and_no_spans(tmp_path):
    data = json.loads((SESSIONS / "demo.json").read_text())
    data["schema_version"] = 1
    for r in data["recordings"]:
        for k in ("id", "role", "fit_span"):
            r.pop(k, None)
    data["recordings"].append(dict(data["recordings"][0]))  # the same file twice
    old = tmp_path / "old.json"
    old.write_text(json.dumps(data))
    s = Session.load(old)
    ids = [r.id for r in s.recordings]
    assert len(set(ids)) == len(ids) and ids[0] == "F01_B01_S01_R01_N.mat"
    assert ids[-1] == "F01_B01_S01_R01_N.mat-2"
    assert all(r.role == "fit" and r.fit_span is None for r in s.recordings)
    s.recordings[1].role = VALIDATE
    s.save(tmp_path / "new.json")
    again = json.loads((tmp_path / "new.json").read_text())
    assert again["schema_version"] == SCHEMA_VERSION == 3
    assert [r["role"] for r in again["recordings"]][:2] == ["fit", "validate"]
    assert Session.load(tmp_path / "new.json").recordings[1].role == VALIDATE


@pytest.mark.parametrize("field, value, words", [
    ("role", "train", "role"), ("fit_span", [2.0, 1.0], "fit_span"),
    ("fit_span", [0, "x"], "fit_span[1]"), ("id", 3, "id")])
def test_bad_roles_and_spans_are_refused_with_the_field_named(tmp_path, field, value, words):
    data = json.loads((SESSIONS / "demo.json").read_text())
    data["recordings"][0][field] = value
    bad = tmp_path / "bad.json"
    bad.write_text(json.dumps(data))
    with pytest.raises(Exception) as exc:
        Session.load(bad)
    assert words in str(exc.value) and "bad.json" in str(exc.value)


def test_a_long_recording_is_fitted_in_windows_that_change_next_to_nothing(hprc_session,
                                                                   hprc_recording,
                                                                   monkeypatch):
    from core.refine import batch_arrays, frames, problem_functions, shared_arrays

    long = tiled_recording(hprc_recording, 12)  # 31 s, 336 phones: two windows of the fit
    # the second half spoken faster: the windows' own labels give other speech rates
    half = long.phones[len(long.phones) // 2].start
    long = replace(long, phones=[
        s if s.start < half else replace(s, start=half + 0.8 * (s.start - half),
                                         end=half + 0.8 * (s.end - half))
        for s in long.phones])
    rate = metrics.recording_rate(long, hprc_session.preset)
    pieces = frames.windows(long, rate)
    assert len(pieces) == 2
    own = [metrics.recording_rate(replace(p, rate_override=None), hprc_session.preset)
           for p in pieces]
    assert abs(own[0] - own[1]) > 0.1 * rate  # so the whole recording's rate must be kept
    assert all(metrics.recording_rate(p, hprc_session.preset) == rate for p in pieces)
    assert sum(p.n_frames for p in pieces) == long.n_frames  # every frame once
    np.testing.assert_array_equal(np.concatenate([p.channels["LO"] for p in pieces]),
                                  long.channels["LO"])
    assert all(p.rest == long.rest for p in pieces)
    options = replace(RefineOptions.from_settings(hprc_session.settings, LO),
                      adapt_offset=False, max_iter=5)

    def residuals(prob):  # compiled, as the refinement runs them (eager jax is slower)
        import jax

        res, _ = problem_functions(prob.variant, prob.use_shape, prob.kinds)
        rows = jax.tree.map(lambda a: a[0], batch_arrays(prob, 1))
        r = np.asarray(jax.jit(res)(prob.g0[0], rows, shared_arrays(prob)))
        return r[prob.rows] / prob.batched.wdata[0]

    windowed = prepare_problem([long], hprc_session.preset, hprc_session, options)
    monkeypatch.setattr(frames, "WINDOW", 10_000)
    whole = prepare_problem([long], hprc_session.preset, hprc_session, options)
    assert windowed.n_pieces == 2 and whole.n_pieces == 1
    # the context segments stand in for the rest of the recording: to well below the
    # sensors' noise (0.01 mm)
    np.testing.assert_allclose(residuals(windowed), residuals(whole), rtol=0, atol=1e-2)
    monkeypatch.undo()
    result = refine([long], hprc_session.preset, hprc_session, options)
    name = next(iter(result.after))
    assert result.ok and result.after[name]["LO"].rmse_mm < result.before[name]["LO"].rmse_mm


def test_recordings_at_different_rates_fit_how_the_targets_follow_the_rate(hprc_session,
                                                                          hprc_recording):
    """The real sentence and the same sentence spoken 25 % faster (its labels and frames
    compressed): their rates differ, so the fit frees T_rate and sets the preset's rate_ref
    to the mean rate; at one rate it does not."""
    rec = hprc_recording
    fast_phones = [replace(s, start=s.start / 1.25, end=s.end / 1.25) for s in rec.phones]
    fast = replace(rec, rate=rec.rate * 1.25, phones=fast_phones, words=[], sensors={},
                   audio=None, rest_override=dict(rec.rest))
    from core.refine import with_rate_reference

    options = RefineOptions.from_settings(hprc_session.settings, LO)
    assert hprc_session.preset.rate_ref is None
    seed = with_rate_reference(hprc_session.preset, [rec, fast], options)
    rates = [metrics.recording_rate(r, hprc_session.preset) for r in (rec, fast)]
    assert rates[1] == pytest.approx(1.25 * rates[0])
    assert seed.rate_ref == pytest.approx(sum(rates) / 2, abs=1e-3)
    prob = prepare_problem([rec, fast], seed, hprc_session, options, names=["normal", "fast"])
    free = {k.name for k in prob.free}
    assert {"T", "T_rate"} <= free
    assert all(k.phoneme != "#" for k in prob.free if k.name == "T_rate")
    one = with_rate_reference(hprc_session.preset, [rec], options)
    assert one.rate_ref is None
    alone = prepare_problem([rec], one, hprc_session, options)
    assert "T_rate" not in {k.name for k in alone.free}


def test_a_plain_refinement_is_judged_in_words_on_the_figures_it_shows():
    """1.14 -> 1.14 mm read "better" when the unrounded after was lower; a validation RMSE
    that rose while the fit's fell is said to overfit."""
    judged = report._judged  # the words of decision_lines for a plain refinement
    assert judged((2.0, 1.5), (1.1412, 1.1398)).startswith(
        "the proposal, as good on the validation parts: validation RMSE 1.14 → 1.14 mm")
    assert judged((2.0, 1.5), (1.20, 1.10)).startswith("the proposal, better on the")
    assert judged((2.0, 1.5), (1.10, 1.30)).startswith(
        "the proposal, worse on the validation parts, it overfits: validation RMSE 1.10 → 1.30")
    assert judged((1.5, 1.6), (1.10, 1.30)).startswith(
        "the proposal, worse on the validation parts: validation")
    assert judged((2.0, 1.5), None) == ("the proposal (fit RMSE 2.00 → 1.50 mm); no validation "
                                        "part judges it")
