"""Measurements of the demo session's tokens (core.measure) and ``coartic measure``."""

from __future__ import annotations

import csv

import numpy as np
import pytest

from cli.main import main
from core.errors import UserError
from core.kinematics import find_gesture, velocity
from core.measure import COLUMNS, measure
from core.metrics import predicted_channel
from core.session import Session
from core.tokens import find_tokens, gesture_span
from tests.paths import SESSIONS

DEMO = SESSIONS / "demo.json"


@pytest.fixture(scope="module")
def demo():
    session = Session.load(DEMO)
    pairs, problems = session.load_all()
    assert not problems, problems
    return session, [(ref.id, rec) for ref, rec in pairs]


@pytest.fixture(scope="module")
def rows(demo):
    session, pairs = demo
    return measure(session.preset, pairs, ["B", "P", "M"])


def _f(text: str) -> float:
    return float(text)


def test_one_row_per_token_channel_and_source(demo, rows):
    session, pairs = demo
    n_tokens = sum(len(find_tokens(session.preset, pairs, q)) for q in ("B", "P", "M"))
    channels = ["LO", "ULO", "LLO", "ULP", "LLP", "LW", "JO"]
    assert len(rows) == n_tokens * len(channels) * 2
    assert all(list(r) == list(COLUMNS) for r in rows)
    assert {r["source"] for r in rows} == {"data", "model"}
    assert [r["channel"] for r in rows[:4]] == ["LO", "LO", "ULO", "ULO"]


def test_figures_follow_from_the_landmarks(demo, rows):
    session, pairs = demo
    recs = dict(pairs)
    complete = [r for r in rows if not r["missing"]]
    assert len(complete) >= 10
    for r in complete:
        assert _f(r["duration_s"]) == pytest.approx(_f(r["offset_s"]) - _f(r["onset_s"]),
                                                    abs=2e-4)
        assert _f(r["time_to_peak_velocity_s"]) == pytest.approx(
            _f(r["peak_velocity_s"]) - _f(r["onset_s"]), abs=2e-4)
        assert _f(r["displacement_mm"]) == pytest.approx(
            _f(r["at_max_constriction_mm"]) - _f(r["at_onset_mm"]), abs=2e-3)
        order = [_f(r[f"{lm}_s"]) for lm in ("onset", "peak_velocity", "max_constriction",
                                              "release", "offset")]
        assert order == sorted(order)
        rec = recs[r["recording"]]
        t = _f(r["max_constriction_s"])
        if r["source"] == "data":
            want = np.interp(t, rec.times, rec.channels[r["channel"]])
        else:  # the model as drawn, evaluated at that very time
            want = predicted_channel(session.preset, rec, r["channel"], np.array([t]))[0]
        assert _f(r["at_max_constriction_mm"]) == pytest.approx(want, abs=0.05)


def test_data_landmarks_are_those_of_the_kinematics(demo, rows):
    session, pairs = demo
    tok = find_tokens(session.preset, pairs, "P")[1]  # the EMU bundle's p
    rec = pairs[tok.index][1]
    x = rec.channels["LO"]
    g = find_gesture(rec.times, x, velocity(rec.times, x), gesture_span(tok, rec))
    (row,) = [r for r in rows if r["recording"] == tok.recording and r["phone"] == "p"
              and r["channel"] == "LO" and r["source"] == "data"]
    for lm in ("onset", "peak_velocity", "max_constriction", "release", "offset"):
        got = getattr(g, lm)
        assert row[f"{lm}_s"] == ("" if got is None else f"{got:.4f}")
    assert row["missing"] == g.missing


def test_missing_landmarks_are_empty_with_their_reason(rows):
    no_onset = [r for r in rows if r["onset_s"] == "" and r["max_constriction_s"] != ""]
    assert no_onset
    for r in no_onset:
        assert r["duration_s"] == "" and r["time_to_peak_velocity_s"] == ""
        assert r["displacement_mm"] == "" and r["at_onset_mm"] == ""
        assert "onset" in r["missing"] or "closing" in r["missing"]
    lacking = [r for r in rows if r["channel"] == "LW" and r["recording"].startswith("dfgspp")]
    assert lacking and all(r["missing"] == "the recording has no channel LW" for r in lacking)
    assert all(r[c] == "" for r in lacking for c in COLUMNS if c.endswith(("_mm", "_mm_s")))


def test_bad_phoneme_channel_and_share_are_refused(demo):
    session, pairs = demo
    with pytest.raises(UserError, match="'BB'.*did you mean B"):
        measure(session.preset, pairs, ["BB"])
    with pytest.raises(UserError, match="channel 'XX'"):
        measure(session.preset, pairs, ["B"], ["LO", "XX"])
    with pytest.raises(UserError, match="share"):
        measure(session.preset, pairs, ["B"], share=1.5)


def test_the_command_writes_the_csv(tmp_path, capsys, rows):
    out = tmp_path / "m.csv"
    assert main(["measure", str(DEMO), "--phones", "B", "P", "M", "--out", str(out)]) == 0
    assert "5 tokens, 70 rows" in capsys.readouterr().out
    with open(out, newline="", encoding="utf-8") as fh:
        got = list(csv.DictReader(fh))
    assert got == rows
    assert main(["measure", str(DEMO), "--phones", "AH B AY", "--channels", "LO", "--out",
                 str(out)]) == 0
    with open(out, newline="", encoding="utf-8") as fh:
        seq = list(csv.DictReader(fh))
    assert len(seq) == 2 and {r["phones"] for r in seq} == {"6 b aI"}
    assert {r["phone"] for r in seq} == {"b"} and {r["query"] for r in seq} == {"AH B AY"}


@pytest.mark.parametrize("args, message", [
    (["--phones", "B", "QX"], "no phone of the session's recordings is 'QX'"),
    (["--phones", "B", "--channels", "XX"], "no recording of the session has the channel"),
    (["--phones", "B", "--share", "0"], "--share must be between 0 and 1"),
])
def test_the_command_says_what_is_wrong_in_one_line(tmp_path, capsys, args, message):
    out = tmp_path / "m.csv"
    assert main(["measure", str(DEMO), *args, "--out", str(out)]) == 2
    err = capsys.readouterr().err
    assert message in err and err.count("\n") == 1
    assert not out.exists()


def test_an_unwritable_output_is_reported_and_nothing_is_left(tmp_path, capsys):
    out = tmp_path / "missing" / "m.csv"
    assert main(["measure", str(DEMO), "--phones", "M", "--out", str(out)]) == 2
    err = capsys.readouterr().err
    assert str(out) in err and "does not exist" in err and err.count("\n") == 1
    assert not out.parent.exists()
    folder = tmp_path / "taken.csv"  # a folder where the file should go
    folder.mkdir()
    assert main(["measure", str(DEMO), "--phones", "M", "--out", str(folder)]) == 2
    assert "is a folder" in capsys.readouterr().err
    assert folder.is_dir() and list(folder.iterdir()) == []


def test_the_command_measures_the_filtered_data_of_a_filtered_session(tmp_path, capsys, rows):
    from core.conditioning import LowPass

    session = Session.load(DEMO)
    session.lowpass = LowPass(6, 4)
    session.save(tmp_path / "filtered.json")
    out = tmp_path / "m.csv"
    assert main(["measure", str(tmp_path / "filtered.json"), "--phones", "B", "P", "M",
                 "--out", str(out)]) == 0
    assert "data: filtered 6 Hz, order 4" in capsys.readouterr().out
    with open(out, newline="", encoding="utf-8") as fh:
        got = list(csv.DictReader(fh))
    data = [(a, b) for a, b in zip(got, rows, strict=True) if a["source"] == "data"]
    assert data and any(a["peak_velocity_mm_s"] != b["peak_velocity_mm_s"] for a, b in data)
