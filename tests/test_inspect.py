"""``coartic inspect``: describes every bundled recording; one line per unreadable file."""

from __future__ import annotations

import argparse
import json
import re

import pytest

from cli.commands import inspect as cmd
from core.errors import UserError
from tests.paths import DATA

BUNDLED = {
    "hprc": DATA / "hprc" / "F01_B01_S01_R01_N.mat",
    "emu": DATA / "emu_ema" / "dfgspp_mo1_prosody_0020_bndl.json",
    "mocha": DATA / "mocha" / "fsew0_001.ema",
    "ag501": DATA / "ag501" / "0021.pos",
}


def run(argv: list[str]) -> int:
    """As cli.main runs a command: its own parser, UserError -> one line and status 2."""
    parser = argparse.ArgumentParser(prog="coartic inspect")
    cmd.add_arguments(parser)
    args = parser.parse_args(argv)
    try:
        return cmd.run(args)
    except UserError as exc:
        print(f"coartic inspect: {exc}", file=__import__("sys").stderr)
        return 2


def channel_row(text: str, ch: str) -> list[str]:
    m = re.search(rf"^\s+{ch}\s+(\S+)\s+(\S+)\s+(\S+)\s+mm\s+(\d+)\s+(.*)$", text, re.M)
    assert m, f"no {ch} row in:\n{text}"
    return list(m.groups())


def test_inspect_describes_every_bundled_recording(capsys):
    assert run([str(p) for p in BUNDLED.values()]) == 0
    out, err = capsys.readouterr()
    assert err == ""
    blocks = out.split("\n\n")
    assert len(blocks) == 4
    hprc, emu, mocha, ag = blocks
    assert "format    mview" in hprc
    assert "rate      100 Hz, 262 frames, 2.620 s" in hprc
    assert "audio     44100 Hz, 2.605 s" in hprc
    assert channel_row(hprc, "LO")[:2] == ["17.52", "35.70"]
    assert channel_row(hprc, "LO")[4] == "UL.z - LL.z"
    assert channel_row(hprc, "LW")[4] == "2*ML.y"
    assert "phones    29: sp DH AH0 B ER1" in hprc
    assert "words     10: sp THE BIRCH" in hprc

    assert "rate      200 Hz, 800 frames, 4.000 s" in emu
    assert channel_row(emu, "LO")[:2] == ["16.35", "31.53"] and channel_row(emu, "LO")[3] == "40"
    assert channel_row(emu, "ULP")[4] == "-UL.y"
    assert "phones    32: &p: z i: a: 6 b aI" in emu
    assert "padding" in emu and "LW" not in emu.split("sensors")[0]

    assert "format    mocha-ascii" in mocha
    assert "rate      500 Hz, 966 frames, 1.932 s" in mocha
    assert "audio     16000 Hz, 2.218 s" in mocha
    assert channel_row(mocha, "ULP")[4] == "-UL.x"
    assert "phones    18: sil breath sil dh i s w" in mocha
    assert "clipped" in mocha

    assert "format    ag50x" in ag
    assert "rate      250 Hz, 5021 frames, 20.084 s" in ag
    assert channel_row(ag, "LO")[:2] == ["7.32", "20.88"]
    assert "CH6=UL(xyz)" in ag and "CH8=JAW(xyz)" in ag
    assert "words     2: spala skavi" in ag and "phones    0" in ag
    assert "unused    CH9" in ag


def test_inspect_json_is_one_object(capsys):
    assert run(["--json", str(BUNDLED["hprc"]), str(BUNDLED["ag501"])]) == 0
    data = json.loads(capsys.readouterr().out)
    assert data["errors"] == []
    h, a = data["recordings"]
    assert h["format"] == "mview" and h["n_frames"] == 262 and h["rate_hz"] == 100.0
    assert h["channels"]["LO"]["min"] == pytest.approx(17.52, abs=0.01)
    assert len(h["phones"]) == 29 and h["phones"][3] == {
        "label": "B", "start": pytest.approx(0.2698, abs=1e-4),
        "end": pytest.approx(0.3696, abs=1e-4)}
    assert a["words"][0] == {"label": "spala", "start": 6.455, "end": 7.382}
    assert a["mapping"] == "ag501"


def test_inspect_segments_mapping_and_labels_options(tmp_path, capsys):
    mapping = tmp_path / "lo.json"
    mapping.write_text(json.dumps({"channels": {"LO": {"sensor": "UL", "axis": "z", "minus":
                                                       {"sensor": "LL", "axis": "z"}}}}))
    labels = tmp_path / "l.lab"
    labels.write_text("0 0.3 sil\n0.3 0.6 a\n")
    assert run(["--segments", "--mapping", str(mapping), "--labels", str(labels),
                str(BUNDLED["hprc"])]) == 0
    out = capsys.readouterr().out
    assert "mapping   custom" in out and "ULO" not in out.split("sensors")[0]
    assert re.search(r"phone\s+0.300\s+0.600\s+a", out)
    assert re.search(r"word\s+0.270\s+0.619\s+BIRCH", out)


def test_inspect_bad_files_one_line_each_and_non_zero(tmp_path, capsys):
    empty = tmp_path / "empty.pos"
    empty.write_bytes(b"")
    junk = tmp_path / "junk.mat"
    junk.write_bytes(b"\x00\x01\x02garbage" * 50)
    status = run([str(empty), str(BUNDLED["mocha"]), str(junk), str(tmp_path / "gone.csv")])
    assert status == 2
    out, err = capsys.readouterr()
    lines = err.strip().splitlines()
    assert lines == [f"coartic inspect: {empty}: empty file",
                     f"coartic inspect: {junk}: not a recording format coartic reads (MVIEW "
                     ".mat, EMU _bndl.json, MOCHA .ema, EST track, AG50x .pos, C3D, CSV/TSV)",
                     f"coartic inspect: {tmp_path / 'gone.csv'}: no such file"]
    assert "mocha-ascii" in out  # the readable one is still described


def test_inspect_bad_mapping_file_is_one_line(tmp_path, capsys):
    bad = tmp_path / "m.json"
    bad.write_text("{oops")
    assert run(["--mapping", str(bad), str(BUNDLED["hprc"])]) == 2
    err = capsys.readouterr().err.strip()
    assert err.startswith(f"coartic inspect: {bad}: the mapping is not valid JSON")
    assert "\n" not in err


def test_inspect_is_registered_with_the_cli():
    from cli.main import COMMANDS

    assert "inspect" in COMMANDS and cmd.NAME == "inspect" and len(cmd.HELP) > 20


def test_a_user_speech_rate_is_described_beside_the_labels_rate():
    from core.loaders import load_recording
    from core.recording import speech_rate

    rec = load_recording(BUNDLED["mocha"])
    labels = speech_rate(rec.phones, rec.label_map)
    plain = cmd.describe(rec)
    assert f"speech    {labels:.1f} phones/s (non-rest phones)" in plain
    text = cmd.describe(rec.with_rate(14.25))
    assert f"speech    14.2 phones/s (set by the user; {labels:.1f} from the labels)" in text
    summary = rec.with_rate(14.25).summary()
    assert summary["speech_rate_per_s"] == 14.25 and summary["speech_rate_set_by_user"]
    assert summary["labels_rate_per_s"] == pytest.approx(labels)
