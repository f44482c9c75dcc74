"""Edited labels in a session: stored beside the recording's reference, applied when it is
loaded, never written to the label file; `coartic fit`, `evaluate` and `synth` use them."""

from __future__ import annotations

import contextlib
import csv
import io
import json
import shutil

import numpy as np
import pytest

from cli.main import main
from core import label_edits as le
from core.errors import UserError
from core.label_edits import PHONES, Tiers
from core.recording import file_checksum
from core.session import Session
from tests.paths import DATA, HPRC, HPRC_SESSION

AG501_LABELS = DATA / "ag501" / "0021.labels.json"


def _edited_session(tmp_path, hprc_session, hprc_recording, shift: float = 0.04):
    """sessions/hprc.json saved in tmp_path with the B of "birch" made ``shift`` s longer
    (its boundary with ER1 moved later)."""
    session = Session.from_json(hprc_session.to_json(), path=HPRC_SESSION)
    t = Tiers.of(hprc_recording)
    x = t.phones[4].start  # B | ER1
    session.recordings[0].edited_labels = le.move_boundary(t, PHONES, x, x + shift).to_json()
    path = tmp_path / "edited.json"
    session.save(path)
    return path, x


def _run(argv):
    buf = io.StringIO()
    with contextlib.redirect_stdout(buf):
        code = main(argv)
    return code, buf.getvalue()


def test_the_session_stores_and_applies_edited_labels(tmp_path, hprc_session, hprc_recording):
    before = file_checksum(HPRC)
    path, x = _edited_session(tmp_path, hprc_session, hprc_recording)
    stored = json.loads(path.read_text())["recordings"][0]["edited_labels"]
    assert stored["phones"][3] == ["B", hprc_recording.phones[3].start, x + 0.04]
    assert stored["words"][2][0] == "BIRCH"
    again = Session.load(path)
    recs, problems = again.load_recordings()
    assert problems == []
    assert recs[0].phones[3].end == pytest.approx(x + 0.04)
    assert recs[0].phones[4].start == pytest.approx(x + 0.04)
    assert file_checksum(HPRC) == before  # the recording (its own labels) untouched
    # unedited, the session is as it was
    assert "edited_labels" not in hprc_session.to_json()["recordings"][0]


def test_edited_labels_that_do_not_fit_are_reported(tmp_path, hprc_session, hprc_recording):
    path, _ = _edited_session(tmp_path, hprc_session, hprc_recording)
    data = json.loads(path.read_text())
    data["recordings"][0]["edited_labels"]["phones"][-1][2] = 9.0  # past the signal (2.62 s)
    path.write_text(json.dumps(data))
    session = Session.load(path)
    with pytest.raises(UserError, match="edited labels do not fit the recording.*outside "
                                        "the signal"):
        session.load_recording(session.recordings[0])
    recs, problems = session.load_recordings()
    assert recs == [] and len(problems) == 1
    data["recordings"][0]["edited_labels"] = {"phones": [["a", 1.0, 0.5]]}
    with pytest.raises(ValueError, match=r"recordings\[0\].edited_labels.phones\[0\]"):
        Session.from_json(data)


def test_evaluate_session_uses_the_edited_labels(tmp_path, hprc_session, hprc_recording):
    plain = tmp_path / "plain.json"
    Session.from_json(hprc_session.to_json(), path=HPRC_SESSION).save(plain)
    edited, _ = _edited_session(tmp_path, hprc_session, hprc_recording, shift=0.06)
    preset = tmp_path / "preset.json"
    hprc_session.preset.save(preset)
    code, files = _run(["evaluate", "--preset", str(preset), str(HPRC), "--json",
                        "--channels", "LO"])
    assert code == 0
    figs = {}
    for name, s in (("plain", plain), ("edited", edited)):
        code, out = _run(["evaluate", "--session", str(s), "--json", "--channels", "LO"])
        assert code == 0
        (rec,) = json.loads(out)["recordings"]
        assert rec["path"] == HPRC.name  # the recording's id in the session
        figs[name] = rec["channels"]["LO"]
    # the session's recording unedited is the file under the same preset
    assert figs["plain"] == json.loads(files)["recordings"][0]["channels"]["LO"]
    assert figs["edited"]["rmse_mm"] != pytest.approx(figs["plain"]["rmse_mm"], abs=1e-4)
    assert figs["edited"]["n"] == figs["plain"]["n"]


def test_evaluate_refuses_files_and_session_together(tmp_path, capsys):
    assert main(["evaluate", "--session", str(HPRC_SESSION), str(HPRC)]) != 0
    assert "not both" in capsys.readouterr().err
    assert main(["evaluate", str(HPRC)]) != 0
    assert "--preset" in capsys.readouterr().err


def _csv(path):
    with open(path, newline="") as fh:
        rows = list(csv.reader(fh))
    return rows[0], np.array(rows[1:], dtype=float)


def test_synth_session_recording_uses_the_edited_labels(tmp_path, hprc_session,
                                                        hprc_recording, capsys):
    edited, x = _edited_session(tmp_path, hprc_session, hprc_recording, shift=0.06)
    plain = tmp_path / "plain.json"
    Session.from_json(hprc_session.to_json(), path=HPRC_SESSION).save(plain)
    out = {}
    for name, s in (("plain", plain), ("edited", edited)):
        target = tmp_path / f"{name}.csv"
        assert main(["synth", "--session", str(s), "--recording", HPRC.name,
                     "--out", str(target), "--channels", "LO"]) == 0
        out[name] = _csv(target)
    (head, a), (_, b) = out["plain"], out["edited"]
    assert head == ["time_s", "LO_mm"] and a.shape == b.shape
    # the lips open later from the longer B: the trajectories differ around it, not at rest
    t = a[:, 0]
    near = (t > x - 0.1) & (t < x + 0.2)
    assert np.max(np.abs(a[near, 1] - b[near, 1])) > 0.1
    assert np.allclose(a[t < 0.1, 1], b[t < 0.1, 1], atol=1e-3)
    assert main(["synth", "--session", str(edited), "--recording", "nope", "--out",
                 str(tmp_path / "x.csv")]) != 0
    assert f"its recordings: {HPRC.name}" in capsys.readouterr().err


def test_fit_uses_the_edited_labels(tmp_path, hprc_session, hprc_recording):
    """The errors `coartic fit` starts from are those of the edited labels (as `evaluate
    --session` computes them), not of the file's."""
    edited, _ = _edited_session(tmp_path, hprc_session, hprc_recording, shift=0.06)
    plain = tmp_path / "plain.json"
    Session.from_json(hprc_session.to_json(), path=HPRC_SESSION).save(plain)
    code, out = _run(["fit", str(edited), "--channels", "LO", "--json"])  # as test_cli_fit
    assert code == 0
    before = json.loads(out)["before"]["recordings"][0]["channels"]["LO"]
    ev = {}
    for name, s in (("plain", plain), ("edited", edited)):
        code, out = _run(["evaluate", "--session", str(s), "--json", "--channels", "LO"])
        ev[name] = json.loads(out)["recordings"][0]["channels"]["LO"]
    assert before["rmse_mm"] == pytest.approx(ev["edited"]["rmse_mm"], rel=1e-6)
    assert before["rmse_mm"] != pytest.approx(ev["plain"]["rmse_mm"], abs=1e-4)


def test_the_label_sidecar_is_never_written(tmp_path):
    """A session whose AG501 sweep has edited phones leaves the sweep's labels file alone."""
    folder = tmp_path / "ag501"
    shutil.copytree(DATA / "ag501", folder)
    sidecar = folder / AG501_LABELS.name
    text = sidecar.read_text()
    session = Session()
    rec = session.add_recording(folder / "0021.pos")
    t = le.split_word(Tiers.of(rec), 0, ["s", "p", "a", "l", "a"])
    session.recordings[0].edited_labels = t.to_json()
    session.save(tmp_path / "s.json")
    (loaded,), _ = Session.load(tmp_path / "s.json").load_recordings()
    assert [p.label for p in loaded.phones] == ["s", "p", "a", "l", "a"]
    assert sidecar.read_text() == text


AG501_SESSION = DATA.parent / "sessions" / "ag501_segmented.json"


def test_the_shipped_ag501_session_holds_the_segmented_words():
    import importlib.util

    session = Session.load(AG501_SESSION)
    (ref,) = session.recordings
    (rec,), problems = session.load_recordings()
    assert problems == []
    spoken = [p for p in rec.phones if p.label != "#"]
    assert [p.label for p in spoken] == list("spala") + list("skavi")
    for w in rec.words:  # each word's edges are phone boundaries
        inside = [p for p in spoken if w.start - 1e-9 <= p.start < w.end]
        assert inside[0].start == w.start and inside[-1].end == w.end
    assert rec.phones[0].start == 0.0 and rec.phones[-1].end == rec.end
    assert ref.fit_span == (rec.words[0].start, rec.words[0].end)
    assert "labels segmented in coartic" in session.extras["notes"]
    # the sweep's own labels file has words only, as it came
    assert "phones" not in json.loads(AG501_LABELS.read_text())
    # the session holds what its script computes from the traces
    spec = importlib.util.spec_from_file_location(
        "make_ag501", DATA.parent / "sessions" / "make_ag501_segmented.py")
    make = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(make)
    from core.loaders import load_recording

    assert make.segmented(load_recording(DATA / "ag501" / "0021.pos")).to_json() == \
        ref.edited_labels


def test_coartic_fit_runs_on_the_segmented_sweep_and_not_without_its_labels(tmp_path,
                                                                            capsys):
    data = json.loads(AG501_SESSION.read_text())
    data["recordings"][0]["path"] = str((DATA / "ag501" / "0021.pos").resolve())
    bare = dict(data, recordings=[{k: v for k, v in data["recordings"][0].items()
                                   if k != "edited_labels"}])
    (tmp_path / "bare.json").write_text(json.dumps(bare))
    assert main(["fit", str(tmp_path / "bare.json")]) != 0
    assert "no fit recording has phone labels" in capsys.readouterr().err
    code, out = _run(["fit", str(AG501_SESSION), "--json", "--max-iter", "3"])
    assert code == 0
    result = json.loads(out)
    before = result["before"]["recordings"][0]["channels"]
    after = result["after"]["recordings"][0]["channels"]
    assert result["status"] in ("converged", "max_iter")
    for ch in ("LO", "JO"):
        assert after[ch]["rmse_mm"] < before[ch]["rmse_mm"]
        assert before[ch]["n"] == round((7.382 - 6.455) * 250)  # the frames of "spala"
