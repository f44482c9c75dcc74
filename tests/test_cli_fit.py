"""coartic fit / evaluate / export: outputs per SPEC section 5, Accept through --out, errors."""

from __future__ import annotations

import json
import shutil

import pytest

from cli.main import main
from core.preset import Preset
from core.session import Session
from tests.paths import EMU, HPRC, MOCHA, SESSIONS


@pytest.fixture(scope="module")
def fitted(tmp_path_factory):
    """`coartic fit sessions/hprc.json --out ... --json`, run once."""
    out = tmp_path_factory.mktemp("fit") / "fitted.json"
    import contextlib
    import io

    buf = io.StringIO()
    with contextlib.redirect_stdout(buf):
        code = main(["fit", str(SESSIONS / "hprc.json"), "--channels", "LO", "--out", str(out),
                     "--json"])
    return code, json.loads(buf.getvalue()), out


def test_fit_prints_one_json_object_before_and_after(fitted):
    code, data, out = fitted
    assert code == 0
    for side in ("before", "after"):
        (rec,) = data[side]["recordings"]
        assert rec["path"].endswith(HPRC.name)
        assert set(rec["channels"]["LO"]) == {"rmse_mm", "mae_mm", "n", "corr",
                                              "baseline_rmse_mm", "adapted"}
        assert rec["channels"]["LO"]["n"] == 262
    assert data["after"]["recordings"][0]["channels"]["LO"]["mae_mm"] <= 0.3
    assert data["before"]["recordings"][0]["channels"]["LO"]["mae_mm"] > 1.0
    assert data["status"] in ("converged", "max_iter") and data["out"] == str(out.resolve())


def test_out_accepts_the_proposal_and_keeps_seed_and_proposal(fitted):
    code, data, out = fitted
    original = Session.load(SESSIONS / "hprc.json")
    written = Session.load(out)
    (entry,) = written.history
    assert entry.accepted is True and entry.id == data["history_id"]
    assert entry.seed == original.preset.to_json()
    assert written.preset.to_json() == entry.proposal
    assert written.preset != original.preset
    assert entry.after[HPRC.name]["LO"]["mae_mm"] <= 0.3
    recs, problems = written.load_recordings()  # paths were rewritten for the new folder
    assert problems == [] and len(recs) == 1


def test_export_writes_the_curated_preset(fitted, tmp_path, capsys):
    code, data, out = fitted
    preset_path = tmp_path / "curated.json"
    assert main(["export", str(out), "--out", str(preset_path)]) == 0
    preset = Preset.load(preset_path)
    assert preset.phonemes == Session.load(out).preset.phonemes
    assert preset.provenance["refinements_accepted"] == [data["history_id"]]
    assert "wrote" in capsys.readouterr().out


def test_evaluate_reports_per_channel_errors(fitted, tmp_path, capsys):
    code, data, out = fitted
    preset_path = tmp_path / "p.json"
    assert main(["export", str(out), "--out", str(preset_path)]) == 0
    capsys.readouterr()
    assert main(["evaluate", "--preset", str(preset_path), str(HPRC), str(MOCHA), "--json",
                 "--channels", "LO"]) == 0
    res = json.loads(capsys.readouterr().out)
    hprc, mocha = res["recordings"]
    assert hprc["path"] == str(HPRC) and mocha["path"] == str(MOCHA)
    # on the recording it was fitted on, the preset does what fit reported
    assert hprc["channels"]["LO"]["mae_mm"] == pytest.approx(
        data["after"]["recordings"][0]["channels"]["LO"]["mae_mm"], rel=1e-9)
    # another speaker and language: worse, but finite and over the recording's own frames
    assert mocha["channels"]["LO"]["n"] == 966
    assert mocha["channels"]["LO"]["mae_mm"] > hprc["channels"]["LO"]["mae_mm"]
    assert main(["evaluate", "--preset", str(preset_path), str(EMU)]) == 0
    text = capsys.readouterr().out
    assert "LO" in text and "mean MAE" in text


def test_fit_without_out_writes_nothing(tmp_path, capsys):
    src = tmp_path / "s.json"
    s = Session.load(SESSIONS / "hprc.json")
    s.recordings[0].rate_override = 14.0  # set by the user: the report says so
    s.save(src)
    before = src.read_bytes()
    assert main(["fit", str(src), "--max-iter", "3"]) == 0
    out, err = capsys.readouterr()
    assert "RMSE before" in out and "pass --out" in out
    # what it decided, per channel, first: nothing validates it in this session
    decided = [line for line in out.splitlines() if line.startswith("decision: ")]
    assert decided and all(" the proposal (fit RMSE " in line
                           and line.endswith("; no validation part judges it")
                           for line in decided)
    assert out.splitlines().index(decided[0]) == 1
    assert f"note: {s.recordings[0].id}: speech rate 14.0 phones/s (set by the user; " in err
    assert src.read_bytes() == before


@pytest.mark.parametrize("argv,words", [
    (["fit", "nope.json"], "no such file"),
    (["fit", str(SESSIONS / "hprc.json"), "--channels", "XX"], "unknown channel"),
    (["fit", str(SESSIONS / "hprc.json"), "--max-iter", "0"], "--max-iter"),
    (["export", "nope.json", "--out", "x.json"], "no such file"),
    (["evaluate", "--preset", "nope.json", str(HPRC)], "no such file"),
])
def test_bad_input_gives_one_line_and_a_non_zero_exit(argv, words, capsys):
    assert main(argv) == 2
    err = capsys.readouterr().err.strip()
    assert words in err and "\n" not in err and err.startswith(f"coartic {argv[0]}:")


def test_a_session_whose_recordings_are_gone_is_refused(tmp_path, capsys):
    s = Session.load(SESSIONS / "hprc.json")
    d = tmp_path / "moved"
    d.mkdir()
    shutil.copy(HPRC, d / HPRC.name)
    s.recordings[0].path = str(d / HPRC.name)
    s.save(tmp_path / "s.json")
    (d / HPRC.name).unlink()
    assert main(["fit", str(tmp_path / "s.json")]) == 2
    err = capsys.readouterr().err
    assert "not found" in err and err.count("\n") == 1
