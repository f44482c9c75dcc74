"""Correlation, rest baseline and speaker adaptation (offset and gain per channel): the metrics,
the preset's speaker profile, ``coartic evaluate --json`` and ``coartic adapt``."""

from __future__ import annotations

import contextlib
import io
import json
import math
import os
from dataclasses import replace

import numpy as np
import pytest

from cli.main import main
from core import metrics, synthesis
from core.adapt import Outcome, adapt
from core.loaders import load_recording
from core.metrics import channel_figures, recording_errors
from core.preset import Preset, SpeakerChannel
from tests.paths import DEMO_PRESET, ROOT

PRESET = DEMO_PRESET
HPRC = ROOT / "data" / "hprc" / "F01_B01_S01_R01_N.mat"
MOCHA = ROOT / "data" / "mocha" / "fsew0_001.ema"
EMU = ROOT / "data" / "emu_ema" / "dfgspp_mo1_prosody_0020_bndl.json"
REAL = [HPRC, MOCHA, EMU]
SPEC_KEYS = {"rmse_mm", "mae_mm", "n", "corr", "baseline_rmse_mm", "adapted"}
ADAPTED_KEYS = {"rmse_mm", "mae_mm", "offset_mm", "gain"}


@pytest.fixture(scope="module")
def real_recordings(demo_preset):
    return [load_recording(p, label_map=demo_preset.label_map) for p in REAL]


def _run(argv):
    out, err = io.StringIO(), io.StringIO()
    with contextlib.redirect_stdout(out), contextlib.redirect_stderr(err):
        code = main([str(a) for a in argv])
    return code, out.getvalue(), err.getvalue()


def _synthetic_recording(preset, rec, offset, gain, noise_mm=0.0, seed=0):
    """SYNTHETIC: the real recording's phones and frames, its LO channel replaced by
    rest + offset + gain * F of ``preset`` (plus Gaussian noise), the rest pinned."""
    rest = rec.rest["LO"]
    f = synthesis.trajectory(preset, rec.phones, rec.times, "LO",
                             speech_rate=metrics.recording_rate(rec, preset))
    lo = rest + offset + gain * f
    lo = lo + np.random.default_rng(seed).normal(0.0, noise_mm, lo.shape)
    return replace(rec, channels={"LO": lo}, rest_override={"LO": rest})


# -- the closed form --------------------------------------------------------------------
def test_synthetic_offset_and_gain_are_recovered_exactly_without_noise(
        demo_preset, hprc_recording):
    rec = _synthetic_recording(demo_preset, hprc_recording, offset=1.7, gain=0.8)
    e = recording_errors(demo_preset, rec, ["LO"])["LO"]
    assert e.adapted.offset_mm == pytest.approx(1.7, abs=1e-6)
    assert e.adapted.gain == pytest.approx(0.8, abs=1e-6)
    assert e.adapted.rmse_mm < 1e-9 and e.corr == pytest.approx(1.0, abs=1e-12)
    assert e.rmse_mm > 1.0  # the raw model is off by the offset and the gain
    # coartic adapt's core fits the same, and the adapted preset reproduces the data
    res = adapt(demo_preset, [rec], ["LO"])
    prof = res.preset.speaker_channel("LO")
    assert prof.offset_mm == pytest.approx(1.7, abs=1e-6)
    assert prof.gain == pytest.approx(0.8, abs=1e-6)
    assert recording_errors(res.preset, rec, ["LO"])["LO"].rmse_mm < 1e-9


def test_synthetic_offset_and_gain_are_recovered_under_small_noise(
        demo_preset, hprc_recording):
    rec = _synthetic_recording(demo_preset, hprc_recording, offset=-2.5, gain=1.3,
                               noise_mm=0.2, seed=4)
    e = recording_errors(demo_preset, rec, ["LO"])["LO"]
    assert e.adapted.offset_mm == pytest.approx(-2.5, abs=0.1)
    assert e.adapted.gain == pytest.approx(1.3, abs=0.05)
    assert e.adapted.rmse_mm == pytest.approx(0.2, rel=0.15)


def test_a_constant_model_has_gain_one_the_mean_residual_as_offset_and_no_r():
    # degenerate case (only a constant model shows it): a model at rest throughout
    obs = np.array([10.0, 12.0, np.nan, 11.0, 15.0])
    e = channel_figures(obs, np.full(5, 10.0), 10.0)
    assert e.n == 4 and e.adapted.gain == 1.0
    assert e.adapted.offset_mm == pytest.approx(np.mean([0.0, 2.0, 1.0, 5.0]))
    assert math.isnan(e.corr) and e.to_json()["corr"] is None
    assert e.baseline_rmse_mm == pytest.approx(e.rmse_mm)
    none = channel_figures(np.array([np.nan]), np.array([1.0]), 0.0)
    assert none.n == 0 and none.to_json()["adapted"] == dict.fromkeys(ADAPTED_KEYS)
    assert metrics.ErrorStats.from_json(e.to_json()).adapted == e.adapted


# -- on the real recordings -------------------------------------------------------------
def test_figures_on_the_real_recordings(demo_preset, real_recordings):
    for rec in real_recordings:
        errs = recording_errors(demo_preset, rec)
        assert errs
        for ch, e in errs.items():
            obs = rec.channels[ch]
            pred = metrics.predicted_channel(demo_preset, rec, ch)
            ok = np.isfinite(obs) & np.isfinite(pred)
            assert e.n == int(ok.sum()) > 100
            # adapting can only help: the raw model is the case offset 0, gain 1
            assert e.adapted.rmse_mm <= e.rmse_mm + 1e-12, (rec.path.name, ch)
            rest = rec.rest[ch]
            by_hand = math.sqrt(float(np.mean((obs[ok] - rest) ** 2)))
            assert e.baseline_rmse_mm == pytest.approx(by_hand, rel=1e-12)
            assert -1.0 <= e.corr <= 1.0
            assert e.corr == pytest.approx(np.corrcoef(obs[ok], pred[ok])[0, 1], abs=1e-12)
            # the adapted errors are those of rest + offset + gain * M, by hand
            m = pred[ok] - rest
            d = rest + e.adapted.offset_mm + e.adapted.gain * m - obs[ok]
            assert e.adapted.rmse_mm == pytest.approx(math.sqrt(np.mean(d * d)), rel=1e-9)
            assert e.adapted.mae_mm == pytest.approx(np.mean(np.abs(d)), rel=1e-9)


def test_pooled_rmse_is_over_frames_not_a_mean_of_rmses(demo_preset, real_recordings):
    samples = [metrics.channel_samples(demo_preset, r, "LO") for r in real_recordings]
    pooled = metrics.pooled_figures(samples)
    per = [s.figures() for s in samples]
    assert pooled.n == sum(e.n for e in per)
    by_frames = math.sqrt(sum(e.rmse_mm ** 2 * e.n for e in per) / pooled.n)
    assert pooled.rmse_mm == pytest.approx(by_frames, rel=1e-12)
    assert pooled.adapted.rmse_mm <= pooled.rmse_mm


# -- the speaker profile in the preset ---------------------------------------------------
def test_the_speaker_profile_round_trips_and_is_absent_by_default(demo_preset):
    assert "speaker" not in demo_preset.to_json()
    assert demo_preset.speaker_channel("LO") == SpeakerChannel(0.0, 1.0)
    p = demo_preset.copy()
    p.speaker["LO"] = SpeakerChannel(1.5, 0.9)
    data = p.to_json()
    assert data["speaker"] == {"LO": {"offset_mm": 1.5, "gain": 0.9}}
    assert Preset.from_json(data) == p


@pytest.mark.parametrize("profile,words", [
    ({"LO": {"gain": -1.0}}, "speaker.LO.gain = -1.0 is out of range"),
    ({"LO": {"gain": 0}}, "speaker.LO.gain = 0.0 is out of range"),
    ({"LO": {"offset_mm": "3"}}, "speaker.LO.offset_mm must be a finite number"),
    ({"LO": {"offset": 3}}, "speaker.LO.offset is not a speaker field"),
    ({"LO": 3}, "speaker.LO must be an object"),
    ([1, 2], "speaker must be an object"),
])
def test_a_bad_speaker_profile_is_refused_naming_the_field(tmp_path, demo_preset, profile,
                                                           words):
    data = demo_preset.to_json()
    data["speaker"] = profile
    path = tmp_path / "bad.json"
    path.write_text(json.dumps(data))
    code, _, err = _run(["evaluate", "--preset", path, HPRC])
    assert code == 2 and words in err and str(path) in err and err.count("\n") == 1


def test_synth_and_the_metrics_apply_the_profile(tmp_path, demo_preset, hprc_recording):
    rec = hprc_recording
    p = demo_preset.copy()
    p.speaker["LO"] = SpeakerChannel(2.0, 0.5)
    rate = metrics.recording_rate(rec, p)
    bare = synthesis.trajectory(demo_preset, rec.phones, rec.times, "LO", speech_rate=rate)
    np.testing.assert_allclose(
        synthesis.trajectory(p, rec.phones, rec.times, "LO", speech_rate=rate),
        2.0 + 0.5 * bare, atol=1e-12)
    np.testing.assert_allclose(
        synthesis.trajectory(p, rec.phones, rec.times, "LO", speech_rate=rate, speaker=False),
        bare, atol=0)
    np.testing.assert_allclose(metrics.predicted_channel(p, rec, "LO"),
                               rec.rest["LO"] + 2.0 + 0.5 * bare, atol=1e-12)
    # synth writes the profiled trajectory (the MOCHA labels, the preset's own rate)
    pp = tmp_path / "p.json"
    p.save(pp)
    cols = {}
    for name, path in (("bare", PRESET), ("prof", pp)):
        out = tmp_path / f"{name}.csv"
        assert _run(["synth", "--preset", path, "--labels", MOCHA.with_suffix(".lab"),
                     "--out", out, "--channels", "LO", "JO"])[0] == 0
        cols[name] = np.loadtxt(out, delimiter=",", skiprows=1)
    np.testing.assert_allclose(cols["prof"][:, 1], 2.0 + 0.5 * cols["bare"][:, 1], atol=1e-5)
    np.testing.assert_allclose(cols["prof"][:, 2], cols["bare"][:, 2], atol=0)


# -- the command line ------------------------------------------------------------------
def test_evaluate_json_has_the_spec_keys(demo_preset):
    code, out, _ = _run(["evaluate", "--preset", PRESET, *REAL, "--json"])
    assert code == 0
    data = json.loads(out)
    assert len(data["recordings"]) == 3
    for rec in data["recordings"]:
        assert rec["channels"]
        for fig in rec["channels"].values():
            assert set(fig) == SPEC_KEYS and set(fig["adapted"]) == ADAPTED_KEYS
            assert fig["adapted"]["rmse_mm"] <= fig["rmse_mm"]
    assert set(data["pooled"]["LO"]) == SPEC_KEYS
    assert data["pooled"]["LO"]["n"] == sum(r["channels"]["LO"]["n"]
                                            for r in data["recordings"])
    assert "speaker" not in data


def test_evaluate_text_has_the_new_columns_and_a_pooled_row():
    code, out, _ = _run(["evaluate", "--preset", PRESET, HPRC, MOCHA, "--channels", "LO"])
    assert code == 0
    lines = out.splitlines()
    assert lines[0] == "data: raw"  # what the figures compare (no --lowpass)
    assert all(w in lines[1] for w in ("RMSE", "MAE", "r", "baseline", "adapted", "gain"))
    pooled_row = [ln for ln in lines if ln.startswith("pooled (2)")][0].split()
    assert pooled_row[2] == "LO"
    # the summary: one channel (not one per recording), its MAE over both recordings' frames
    summary = [ln for ln in lines if ln.startswith("mean MAE")][0]
    assert summary.startswith("mean MAE over 1 channel(s), each pooled over 2 recordings")
    assert summary.split(": ")[1] == f"{pooled_row[4]} mm"


def _evaluate(preset_path, recs):
    code, out, _ = _run(["evaluate", "--preset", preset_path, *recs, "--json"])
    assert code == 0
    return json.loads(out)


@pytest.mark.parametrize("recs", [[HPRC], [MOCHA], [HPRC, MOCHA]],
                         ids=["hprc", "mocha", "hprc+mocha"])
def test_adapt_writes_a_profile_that_evaluate_applies(tmp_path, recs):
    out = tmp_path / "adapted.json"
    code, text, _ = _run(["adapt", "--preset", PRESET, *recs, "--out", out])
    assert code == 0 and f"wrote {out}" in text
    p2 = Preset.load(out)
    assert p2.speaker and p2.phonemes == Preset.load(PRESET).phonemes
    assert p2.provenance["speaker"]["recordings"] == [r.name for r in recs]
    before, after = _evaluate(PRESET, recs), _evaluate(out, recs)
    for ch, fig in before["pooled"].items():
        # the raw RMSE of the adapted preset is the adapted RMSE of the original
        assert after["pooled"][ch]["rmse_mm"] == pytest.approx(
            fig["adapted"]["rmse_mm"], abs=1e-9)
        assert after["pooled"][ch]["adapted"]["gain"] == pytest.approx(1.0, abs=1e-9)
        assert after["pooled"][ch]["adapted"]["offset_mm"] == pytest.approx(0.0, abs=1e-9)
        assert after["pooled"][ch]["corr"] == pytest.approx(fig["corr"], abs=1e-9)
        assert after["pooled"][ch]["baseline_rmse_mm"] == fig["baseline_rmse_mm"]
        assert p2.speaker[ch].gain == pytest.approx(fig["adapted"]["gain"], abs=1e-12)
    if len(recs) == 1:
        for ch, fig in before["recordings"][0]["channels"].items():
            assert after["recordings"][0]["channels"][ch]["rmse_mm"] == pytest.approx(
                fig["adapted"]["rmse_mm"], abs=1e-9)
    assert after["speaker"] == {c: p.to_json() for c, p in p2.speaker.items()}


def test_adapting_an_adapted_preset_composes_the_profiles(tmp_path):
    p2, p3 = tmp_path / "p2.json", tmp_path / "p3.json"
    assert _run(["adapt", "--preset", PRESET, HPRC, "--out", p2, "--channels", "LO"])[0] == 0
    assert _run(["adapt", "--preset", p2, MOCHA, "--out", p3, "--channels", "LO"])[0] == 0
    direct = _evaluate(PRESET, [MOCHA])["recordings"][0]["channels"]["LO"]
    twice = _evaluate(p3, [MOCHA])["recordings"][0]["channels"]["LO"]
    assert twice["rmse_mm"] == pytest.approx(direct["adapted"]["rmse_mm"], abs=1e-9)


def test_adapt_refuses_a_negative_gain_and_writes_nothing(tmp_path):
    out = tmp_path / "p.json"
    # on the EMU utterance the model's ULP moves against the data (r < 0)
    code, text, err = _run(["adapt", "--preset", PRESET, EMU, "--out", out])
    assert code == 2 and not out.exists() and text == ""
    assert err.startswith("coartic adapt: ") and err.count("\n") == 1
    assert "ULP: the best gain is -" in err and "nothing written" in err
    # leaving that channel out, the rest is adapted
    chans = ["LO", "LLO", "JO"]
    assert _run(["adapt", "--preset", PRESET, EMU, "--out", out, "--channels", *chans])[0] == 0
    assert sorted(Preset.load(out).speaker) == sorted(chans)


def test_adapt_skips_a_channel_with_too_few_frames(tmp_path, demo_preset, real_recordings):
    hprc, mocha, _ = real_recordings
    out = tmp_path / "p.json"
    # LW: only HPRC has it (262 frames); LO: 262 + 966
    code, text, err = _run(["adapt", "--preset", PRESET, HPRC, MOCHA, "--out", out,
                            "--channels", "LO", "LW", "--min-frames", "500"])
    assert code == 0 and "LW skipped: 262 finite frames" in err
    assert sorted(Preset.load(out).speaker) == ["LO"]
    res = adapt(demo_preset, [hprc, mocha], ["LO", "LW"], min_frames=500)
    assert res.channels["LW"].outcome is Outcome.TOO_FEW_FRAMES
    assert res.channels["LO"].outcome is Outcome.ADAPTED
    assert demo_preset.speaker == {}  # the caller's preset is untouched
    # nothing at all to adapt: refused, nothing written
    out2 = tmp_path / "q.json"
    code, _, err = _run(["adapt", "--preset", PRESET, HPRC, "--out", out2, "--min-frames",
                         "5000"])
    assert code == 2 and "no channel could be adapted" in err and not out2.exists()


@pytest.mark.parametrize("argv,words", [
    (["--min-frames", "1"], "--min-frames must be at least 2"),
    (["--max-gain", "0.5"], "--max-gain must be a number above 1"),
    (["--channels", "XX"], "unknown channel 'XX'"),
])
def test_adapt_bad_options_give_one_line(tmp_path, argv, words):
    code, _, err = _run(["adapt", "--preset", PRESET, HPRC, "--out", tmp_path / "p.json",
                         *argv])
    assert code == 2 and words in err and err.count("\n") == 1


def test_adapt_to_an_unwritable_place_says_so(tmp_path):
    folder = tmp_path / "a_folder"
    folder.mkdir()
    code, _, err = _run(["adapt", "--preset", PRESET, HPRC, "--out", folder])
    assert code == 2 and str(folder) in err and "cannot write the preset" in err
    assert err.count("\n") == 1 and list(tmp_path.iterdir()) == [folder]


@pytest.mark.skipif(not os.path.isdir("/proc/self"), reason="needs Linux's /proc")
def test_adapt_says_cannot_write_once(tmp_path):
    out = "/proc/coartic_preset.json"  # a folder no file can be made in
    code, _, err = _run(["adapt", "--preset", PRESET, HPRC, "--out", out])
    assert code == 2 and out in err and err.count("cannot write") == 1, err
    assert "cannot write the preset (" in err
