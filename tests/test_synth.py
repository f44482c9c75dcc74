"""coartic synth: labelled phones in, trajectories out, on the bundled HPRC sentence's labels."""

from __future__ import annotations

import csv

import numpy as np
import pytest
from praatio import textgrid

from cli.main import main
from core.loaders import load_recording
from core.preset import Preset
from core.recording import speech_rate
from core.synthesis import trajectory
from tests.paths import HPRC, ROOT

PRESET = ROOT / "sessions" / "demo_preset.json"


@pytest.fixture(scope="module")
def hprc():
    return load_recording(HPRC)


def _read(path):
    with open(path, newline="") as fh:
        rows = list(csv.reader(fh))
    return rows[0], np.array(rows[1:], dtype=float)


def test_textgrid_of_the_hprc_sentence_gives_the_model_trajectory(tmp_path, hprc):
    tg = textgrid.Textgrid()
    entries = [(s.start, s.end, s.label) for s in hprc.phones]
    tg.addTier(textgrid.IntervalTier("words", [(entries[0][0], entries[-1][1], "sentence")],
                                     entries[0][0], entries[-1][1]))
    tg.addTier(textgrid.IntervalTier("phones", entries, entries[0][0], entries[-1][1]))
    tg_path = tmp_path / "birch.TextGrid"
    tg.save(str(tg_path), format="long_textgrid", includeBlankSpaces=True)
    out = tmp_path / "birch.csv"
    assert main(["synth", "--preset", str(PRESET), "--labels", str(tg_path), "--out", str(out),
                 "--rate", "200", "--channels", "LO", "ULP"]) == 0
    header, data = _read(out)
    assert header == ["time_s", "LO_mm", "ULP_mm"]
    t = data[:, 0]
    np.testing.assert_allclose(np.diff(t), 1 / 200, atol=1e-6)
    assert t[0] == pytest.approx(hprc.phones[0].start, abs=1e-6)
    preset = Preset.load(PRESET)
    rate = speech_rate(hprc.phones, preset.label_map)
    want = trajectory(preset, hprc.phones, t, "LO", speech_rate=rate)
    np.testing.assert_allclose(data[:, 1], want, atol=2e-6)
    # the bilabials close the lips: lip opening in /b/ of "birch" below its vowel's
    b = next(s for s in hprc.phones if s.label.startswith("B"))
    er = next(s for s in hprc.phones if s.start >= b.end)
    lo_b = data[(t >= b.start) & (t < b.end), 1].min()
    lo_er = data[(t >= er.start) & (t < er.end), 1].max()
    assert lo_b < lo_er - 1.0


def test_lab_in_seconds_and_in_htk_units_agree(tmp_path, hprc):
    sec = tmp_path / "s.lab"
    htk = tmp_path / "h.lab"
    sec.write_text("".join(f"{s.start:.7f} {s.end:.7f} {s.label}\n" for s in hprc.phones))
    htk.write_text("".join(f"{round(s.start * 1e7)} {round(s.end * 1e7)} {s.label}\n"
                           for s in hprc.phones))
    outs = []
    for lab in (sec, htk):
        out = tmp_path / (lab.stem + ".csv")
        assert main(["synth", "--preset", str(PRESET), "--labels", str(lab), "--out",
                     str(out)]) == 0
        outs.append(_read(out))
    assert outs[0][0] == outs[1][0] and outs[0][0][0] == "time_s"
    assert len(outs[0][0]) == 1 + len(Preset.load(PRESET).channel_names())
    np.testing.assert_allclose(outs[0][1], outs[1][1], atol=1e-5)


def test_rest_values_give_absolute_positions(tmp_path, hprc):
    lab = tmp_path / "s.lab"
    lab.write_text("".join(f"{s.start} {s.end} {s.label}\n" for s in hprc.phones))
    a, b = tmp_path / "a.csv", tmp_path / "b.csv"
    main(["synth", "--preset", str(PRESET), "--labels", str(lab), "--out", str(a),
          "--channels", "LO"])
    main(["synth", "--preset", str(PRESET), "--labels", str(lab), "--out", str(b),
          "--channels", "LO", "--rest", "LO=25.2"])
    np.testing.assert_allclose(_read(b)[1][:, 1] - _read(a)[1][:, 1], 25.2, atol=1e-6)


@pytest.mark.parametrize(
    "content, extra, words",
    [
        ("0.0 0.1 sil\n0.05 0.2 B\n", [], ["overlap"]),
        ("0.0 0.1 sil\nzero 0.2 B\n", [], ["line 2"]),
        ("", [], ["empty"]),
        ("0.0 0.1 sil\n", ["--rate", "0"], ["--rate"]),
        ("0.0 0.1 sil\n", ["--channels", "LIPS"], ["unknown channel", "LIPS"]),
        ("0.0 0.1 sil\n", ["--tier", "nope"], []),
    ],
)
def test_bad_input_gives_one_line_and_no_file(tmp_path, capsys, content, extra, words):
    lab = tmp_path / "bad.lab"
    lab.write_text(content)
    out = tmp_path / "out.csv"
    code = main(["synth", "--preset", str(PRESET), "--labels", str(lab), "--out", str(out),
                 *extra])
    err = capsys.readouterr().err.strip()
    if extra[:1] == ["--tier"]:  # a .lab has no tiers: the option does not apply
        assert code == 0
        return
    assert code == 2 and not out.exists()
    assert len(err.splitlines()) == 1 and err.startswith("coartic synth:")
    for w in words:
        assert w in err


def test_a_broken_preset_is_named(tmp_path, capsys):
    bad = tmp_path / "p.json"
    bad.write_text('{"phonemes": {"B": {"LO": {"k_R": 3}}}}')
    lab = tmp_path / "s.lab"
    lab.write_text("0 0.1 B\n")
    assert main(["synth", "--preset", str(bad), "--labels", str(lab), "--out",
                 str(tmp_path / "o.csv")]) == 2
    err = capsys.readouterr().err
    assert str(bad) in err and "phonemes.B.LO.k_R" in err
