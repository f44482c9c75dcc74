"""A preset keyed by the user's own symbols: the demo preset re-keyed in Italian SAMPA (the
paper's ``a``, ``p``, ``b``, ``m``, ...) serves labels in those symbols and in ARPAbet alike,
through the one lookup that ``synth``, ``evaluate``, ``fit`` and the window share."""

from __future__ import annotations

import dataclasses
import json

import numpy as np
import pytest

from cli.main import main
from core.refine import RefineOptions, prepare_problem
from tests.paths import DEMO_PRESET, HPRC
from tests.recordings import italian_labels, italian_preset


@pytest.fixture
def it_preset(demo_preset, tmp_path):
    preset = italian_preset(demo_preset)
    assert {"a", "p", "b", "m", "i", "u", "t", "d", "s"} <= set(preset.phonemes)
    path = tmp_path / "italiano.json"
    preset.save(path)
    return preset, path


def _lab(path, segments):
    path.write_text("".join(f"{s.start:.7f} {s.end:.7f} {s.label}\n" for s in segments))
    return path


def _csv(path):
    return np.loadtxt(path, delimiter=",", skiprows=1)


def test_synth_of_italian_labels_under_an_italian_preset(tmp_path, capsys, it_preset,
                                                         demo_preset, hprc_recording):
    _, preset_path = it_preset
    phones = italian_labels(hprc_recording.phones, demo_preset.label_map)
    assert {"a", "b", "m", "p"} <= {s.label for s in phones}
    it_out, ar_out = tmp_path / "it.csv", tmp_path / "ar.csv"
    assert main(["synth", "--preset", str(preset_path), "--labels",
                 str(_lab(tmp_path / "it.lab", phones)), "--out", str(it_out)]) == 0
    err = capsys.readouterr().err
    assert "no entry" not in err and "class" not in err, err
    assert main(["synth", "--preset", str(DEMO_PRESET), "--labels",
                 str(_lab(tmp_path / "ar.lab", hprc_recording.phones)), "--out",
                 str(ar_out)]) == 0
    it, ar = _csv(it_out), _csv(ar_out)
    assert np.ptp(it[:, 1]) > 5.0  # LO moves: the bilabials close, the vowels open
    assert np.array_equal(it, ar)  # the same values as the ARPAbet preset on ARPAbet labels
    # ARPAbet labels under the Italian keys: keys and labels read by the same tables
    mixed = tmp_path / "mixed.csv"
    assert main(["synth", "--preset", str(preset_path), "--labels",
                 str(tmp_path / "ar.lab"), "--out", str(mixed)]) == 0
    assert np.array_equal(_csv(mixed), ar)


def test_evaluate_reads_the_keys_as_the_labels(capsys, it_preset):
    _, preset_path = it_preset
    figures = []
    for preset in (preset_path, DEMO_PRESET):
        assert main(["evaluate", "--json", "--preset", str(preset), str(HPRC)]) == 0
        out = json.loads(capsys.readouterr().out)
        figures.append(out["recordings"][0]["channels"])
    assert figures[0] == figures[1]
    assert figures[0]["LO"]["rmse_mm"] < figures[0]["LO"]["baseline_rmse_mm"]


def test_fit_seeds_and_ties_the_keys_by_their_phonemes(it_preset, demo_preset,
                                                       hprc_recording):
    preset, _ = it_preset
    opts = RefineOptions(channels=["LO"], tie="class", tie_level="place", min_tokens=2)
    rec = hprc_recording
    relabelled = dataclasses.replace(rec, phones=italian_labels(rec.phones,
                                                                demo_preset.label_map))

    def seeds(problem, p):  # {(the phonemes sharing it, name): seed}
        return {(frozenset(map(p.model_phoneme, f.members or (f.key.phoneme,))), f.key.name):
                f.g0 for f in problem.params[0]}

    theirs = seeds(prepare_problem([rec], demo_preset, None, opts), demo_preset)
    assert len(theirs) > 10 and any(len(members) > 1 for members, _ in theirs)
    for r in (rec, relabelled):
        assert seeds(prepare_problem([r], preset, None, opts), preset) == theirs
