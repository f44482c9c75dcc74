"""``coartic session new``: sessions gathered from the bundled recordings as files, folders,
EMU databases and list files, with roles and speakers; every bad input is one line and the
rest is kept."""

from __future__ import annotations

import json
import shutil

import pytest

from cli.main import main
from core.preset import Preset
from core.session import Session
from tests.paths import DATA, DEMO_PRESET, EMU, HPRC, MOCHA

HPRC_PATTERN = r"^([FM]\d+)_"
EMU_CFG = EMU.parent / "ema_DBconfig.json"


def _new(capsys, *args):
    """Run ``coartic session new``; its exit status and its stderr lines."""
    code = main(["session", "new", *map(str, args)])
    return code, capsys.readouterr().err.splitlines()


def _opened(path):
    """The session written at ``path``, reopened, and its recordings loaded (none may fail)."""
    s = Session.load(path)
    pairs, problems = s.load_all()
    assert problems == [] and len(pairs) == len(s.recordings)
    return s, pairs


def _mocha_copy(folder, name=MOCHA.name):
    folder.mkdir(parents=True, exist_ok=True)
    shutil.copy(MOCHA, folder / name)
    shutil.copy(MOCHA.with_suffix(".lab"), (folder / name).with_suffix(".lab"))
    return folder / name


def _emu_database(root):
    """``ema_emuDB`` with the bundled EMU bundle in two sessions (speakers ``spk1``, ``spk2``),
    one bundle folder without its bundle and one truncated bundle."""
    db = root / "ema_emuDB"
    for ses, name in (("spk1", "a"), ("spk2", "b")):
        (db / f"{ses}_ses" / f"{name}_bndl").mkdir(parents=True)
        shutil.copy(EMU, db / f"{ses}_ses" / f"{name}_bndl" / f"{name}_bndl.json")
    shutil.copy(EMU_CFG, db / "ema_DBconfig.json")
    (db / "spk2_ses" / "empty_bndl").mkdir()
    cut = db / "spk2_ses" / "cut_bndl" / "cut_bndl.json"
    cut.parent.mkdir()
    cut.write_bytes(EMU.read_bytes()[:5000])
    return db


def test_a_folder_takes_every_recording_under_it_with_its_labels(tmp_path, capsys,
                                                                  demo_preset):
    out = tmp_path / "s.json"
    code, err = _new(capsys, out, "--fit", DATA)
    assert code == 0, err
    s, pairs = _opened(out)
    assert sorted(r.name for r in s.recordings) == sorted(
        [HPRC.name, MOCHA.name, EMU.name, "0021.pos"])
    assert {r.role for r in s.recordings} == {"fit"} and all(r.speaker is None
                                                             for r in s.recordings)
    sidecars = {rec.path.name: rec.labels_path.name for _, rec in pairs
                if rec.labels_path is not None and rec.labels_path != rec.path}
    assert sidecars == {MOCHA.name: "fsew0_001.lab", "0021.pos": "0021.labels.json"}
    # no --preset: the bundled default preset, as the window starts from
    assert s.preset.to_json() == demo_preset.to_json()
    assert err[0].startswith(f"wrote {out}: 4 recording(s)") and "fit: 4" in err[1]


def test_a_study_folder_gets_paths_relative_to_the_sessions_folder(tmp_path, capsys,
                                                                    demo_preset):
    preset = tmp_path / "p.json"
    mine = Preset.from_json(demo_preset.to_json())
    mine.phonemes["B"]["LO"]["T"] += 1.0  # not the default preset
    mine.save(preset)
    ema = tmp_path / "study" / "ema"
    _mocha_copy(ema / "s1")
    shutil.copy(HPRC, ema / HPRC.name)
    out = tmp_path / "study" / "sessions" / "s.json"
    code, err = _new(capsys, out, "--fit", ema, "--preset", preset)
    assert code == 0, err
    raw = json.loads(out.read_text())
    assert [r["path"] for r in raw["recordings"]] == [f"../ema/{HPRC.name}",
                                                      f"../ema/s1/{MOCHA.name}"]
    s, _ = _opened(out)
    assert s.preset.to_json() == Preset.load(preset).to_json()


def test_an_emu_database_names_its_speakers_and_lists_its_broken_bundles(tmp_path, capsys):
    db = _emu_database(tmp_path)
    out = tmp_path / "s.json"
    code, err = _new(capsys, out, "--validate", db)
    assert code == 0, err
    s, pairs = _opened(out)
    assert [(r.name, r.role, r.speaker) for r in s.recordings] == [
        ("a_bndl.json", "validate", "spk1"), ("b_bndl.json", "validate", "spk2")]
    assert all(rec.phones for _, rec in pairs)
    broken = [line for line in err if "cut_bndl" in line or "empty_bndl" in line]
    assert len(broken) == 2 and all(line.startswith("coartic session new: ") for line in broken)
    assert any("validate: 2 (spk1 1, spk2 1)" in line for line in err)


def test_a_list_file_gives_roles_and_speakers_and_names_its_missing_paths(tmp_path, capsys):
    ema = tmp_path / "ema"
    mocha = _mocha_copy(ema)
    shutil.copy(HPRC, ema / HPRC.name)
    lists = tmp_path / "lists"
    lists.mkdir()
    (lists / "corpus.txt").write_text(
        "# path, role, speaker\n"
        f"../ema/{HPRC.name}\tvalidate\tspeaker one\n"
        f"{mocha}  fit  fsew0   # the MOCHA sentence\n"
        "\n"
        "../ema/nothere.mat validate\n"
        f"{EMU} spk9\n"
        f"{EMU} fit spk9 extra\n")
    out = tmp_path / "s.json"
    code, err = _new(capsys, out, "--list", lists / "corpus.txt")
    assert code == 0, err
    s, _ = _opened(out)
    assert [(r.name, r.role, r.speaker) for r in s.recordings] == [
        (HPRC.name, "validate", "speaker one"), (MOCHA.name, "fit", "fsew0"),
        (EMU.name, "fit", "spk9")]
    problems = [line for line in err if line.startswith("coartic session new: ")]
    assert len(problems) == 2
    assert "nothere.mat" in problems[0] and "not found" in problems[0]
    assert "line 7" in problems[1] and "corpus.txt" in problems[1]


def test_the_speaker_pattern_names_hprc_speakers_and_says_whom_it_misses(tmp_path, capsys):
    folder = tmp_path / "hprc"
    folder.mkdir()
    shutil.copy(HPRC, folder / HPRC.name)
    shutil.copy(HPRC, folder / "M02_B01_S01_R01_N.mat")
    _mocha_copy(folder)
    out = tmp_path / "s.json"
    code, err = _new(capsys, out, "--fit", folder, "--speaker-pattern", HPRC_PATTERN)
    assert code == 0, err
    s, _ = _opened(out)
    assert {r.name: r.speaker for r in s.recordings} == {
        HPRC.name: "F01", "M02_B01_S01_R01_N.mat": "M02", MOCHA.name: None}
    assert any("does not match 1 of 3" in line and MOCHA.name in line for line in err)
    # a pattern without a group takes its whole match
    code, err = _new(capsys, tmp_path / "t.json", "--fit", folder, "--speaker-pattern",
                     r"^[FM]\d+")
    assert {r.name: r.speaker for r in Session.load(tmp_path / "t.json").recordings}[
        HPRC.name] == "F01"


def test_a_speaker_pattern_that_matches_nothing_says_so_naming_a_file(tmp_path, capsys):
    out = tmp_path / "s.json"
    code, err = _new(capsys, out, "--fit", MOCHA, "--speaker-pattern", HPRC_PATTERN)
    assert code == 0
    assert any("matches no file name" in line and MOCHA.name in line for line in err)
    assert Session.load(out).recordings[0].speaker is None


def test_a_recording_given_twice_is_taken_once(tmp_path, capsys):
    out = tmp_path / "s.json"
    code, err = _new(capsys, out, "--fit", HPRC, HPRC, "--validate", HPRC.parent)
    assert code == 0
    s, _ = _opened(out)
    assert [(r.name, r.role) for r in s.recordings] == [(HPRC.name, "fit")]
    twice = [line for line in err if "given more than once" in line]
    assert len(twice) == 2 and all(HPRC.name in line for line in twice)


@pytest.mark.parametrize("make, words", [
    (lambda d: d.mkdir(), "no recordings in this folder"),
    (lambda d: (d.mkdir(), shutil.copy(DATA / "mocha" / "LICENCE.txt", d)),
     "none a recording coartic reads"),
])
def test_a_folder_without_recordings_writes_nothing(tmp_path, capsys, make, words):
    folder = tmp_path / "empty"
    make(folder)
    out = tmp_path / "s.json"
    code, err = _new(capsys, out, "--fit", folder)
    assert code == 2 and not out.exists()
    assert any(words in line and "empty" in line for line in err)
    assert "not written" in err[-1]


def test_a_list_of_missing_paths_writes_nothing_and_names_each(tmp_path, capsys):
    (tmp_path / "l.txt").write_text("a.mat\nb/c.ema fit x\n")
    code, err = _new(capsys, tmp_path / "s.json", "--list", tmp_path / "l.txt")
    assert code == 2 and not (tmp_path / "s.json").exists()
    assert "a.mat: not found" in err[0] and "c.ema: not found" in err[1]


def test_a_broken_recording_is_named_and_the_others_kept(tmp_path, capsys):
    cut = tmp_path / "cut.mat"
    cut.write_bytes(HPRC.read_bytes()[:3000])
    code, err = _new(capsys, tmp_path / "s.json", "--fit", cut, MOCHA)
    assert code == 0
    assert [r.name for r in Session.load(tmp_path / "s.json").recordings] == [MOCHA.name]
    assert any("cut.mat" in line for line in err)


def test_an_existing_session_is_kept_without_force(tmp_path, capsys):
    out = tmp_path / "s.json"
    out.write_text("mine")
    code, err = _new(capsys, out, "--fit", MOCHA)
    assert code == 2 and out.read_text() == "mine" and "--force" in err[0]
    code, err = _new(capsys, out, "--fit", MOCHA, "--force")
    assert code == 0 and [r.name for r in Session.load(out).recordings] == [MOCHA.name]


def test_a_bad_speaker_pattern_is_one_line_and_writes_nothing(tmp_path, capsys):
    code, err = _new(capsys, tmp_path / "s.json", "--fit", MOCHA, "--speaker-pattern", "([F")
    assert code == 2 and len(err) == 1 and "([F" in err[0]
    assert not (tmp_path / "s.json").exists()


def test_the_default_preset_is_the_bundled_one():
    from core.files import DEFAULT_PRESET, bundled

    assert bundled(DEFAULT_PRESET) == DEMO_PRESET


def test_a_missing_list_file_is_one_line_naming_it(tmp_path, capsys):
    code, err = _new(capsys, tmp_path / "s.json", "--list", tmp_path / "nolist.txt")
    assert code == 2 and len(err) == 1 and "nolist.txt" in err[0]
    assert "Traceback" not in err[0] and not (tmp_path / "s.json").exists()
