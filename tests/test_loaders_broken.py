"""A corpus of broken inputs, made in tmp_path from the real files: each gets a clean one-line
error naming the file and the problem (never a traceback, a hang, or silently wrong data)."""

from __future__ import annotations

import base64
import json
import shutil
import subprocess
import sys
from collections.abc import Callable
from pathlib import Path

import numpy as np
import pytest
import scipy.io

from core.errors import FormatError, UserError
from core.loaders import load_recording
from tests.paths import DATA, EMU, HPRC, MOCHA, ROOT

EMU_DIR = DATA / "emu_ema"
AG501 = DATA / "ag501" / "0021.pos"


def emu_copy(tmp: Path, edit: Callable[[dict], None] | None = None, config: bool = True
             ) -> Path:
    bundle = json.loads(EMU.read_text())
    if edit:
        edit(bundle)
    out = tmp / EMU.name
    out.write_text(json.dumps(bundle))
    if config:
        shutil.copy(EMU_DIR / "ema_DBconfig.json", tmp)
    return out


def shorten_track(bundle: dict, ext: str = "upper_lip", cut: int = 240) -> None:
    """Drop ``cut`` bytes from the end of one SSFF track (24 bytes = one record)."""
    for f in bundle["ssffFiles"]:
        if f["fileExtension"] == ext:
            raw = base64.b64decode(f["data"])
            f["data"] = base64.b64encode(raw[: len(raw) - cut]).decode()


def mview_struct(path: Path, signals: dict[str, np.ndarray], phones=None) -> Path:
    dt = [("NAME", "O"), ("SRATE", "O"), ("SIGNAL", "O"), ("PHONES", "O")]
    recs = np.zeros((1, len(signals)), dtype=dt)
    for j, (name, sig) in enumerate(signals.items()):
        recs[0, j] = (name, 100.0, sig, np.zeros((0, 0)))
    if phones is not None:
        ph = np.zeros((1, len(phones)), dtype=[("LABEL", "O"), ("OFFS", "O")])
        for j, (lab, a, b) in enumerate(phones):
            ph[0, j] = (lab, np.array([[a, b]]))
        recs[0, 0]["PHONES"] = ph
    scipy.io.savemat(str(path), {"rec": recs})
    return path


def csv_with_lab(tmp: Path, lab: str, n: int = 100) -> Path:
    t = np.arange(n) / 100
    (tmp / "r.csv").write_text("time,LO\n" + "".join(f"{v:.2f},{20 + v}\n" for v in t))
    (tmp / "r.lab").write_bytes(lab.encode("latin-1") if isinstance(lab, str) else lab)
    return tmp / "r.csv"


def textgrid_bytes() -> bytes:
    return (
        'File type = "ooTextFile"\nObject class = "TextGrid"\n\nxmin = 0\nxmax = 1\n'
        "tiers? <exists>\nsize = 1\nitem []:\n    item [1]:\n        class = \"IntervalTier\"\n"
        '        name = "phones"\n        xmin = 0\n        xmax = 1\n'
        "        intervals: size = 2\n        intervals [1]:\n            xmin = 0\n"
        '            xmax = 0.5\n            text = "Gr\u00fc\u00dfe"\n        intervals [2]:\n'
        '            xmin = 0.5\n            xmax = 1\n            text = "a"\n'
    ).encode("latin-1")


# name -> (make(tmp) -> path of the recording to load, kwargs, expected message fragment,
#          the file the message must name, relative to tmp; None = the returned path)
CASES: dict[str, tuple] = {
    "empty .mat": (lambda t: _write(t / "x.mat", b""), {}, "empty file", None),
    "empty .json": (lambda t: _write(t / "x_bndl.json", b""), {}, "empty file", None),
    "empty .pos": (lambda t: _write(t / "x.pos", b""), {}, "empty file", None),
    "blank .csv": (lambda t: _write(t / "x.csv", b"\n\n  \n"), {}, "empty file", None),
    "truncated .mat": (lambda t: _write(t / "x.mat", HPRC.read_bytes()[:5000]), {},
                       "cannot read the MAT file", None),
    "MAT without an MVIEW struct": (
        lambda t: (scipy.io.savemat(str(t / "x.mat"), {"x": np.arange(5.0)}), t / "x.mat")[1],
        {}, "no MVIEW struct", None),
    "MVIEW sensors of mismatched lengths": (
        lambda t: mview_struct(t / "x.mat", {"UL": np.ones((100, 6)), "LL": np.ones((90, 6))}),
        {}, "different numbers of frames (LL 90; others 100)", None),
    "MVIEW phones past the end": (
        lambda t: mview_struct(t / "x.mat", {"UL": np.random.default_rng(0).normal(size=(100, 6)),
                                             "LL": np.ones((100, 6))},
                               phones=[("sp", 0.0, 0.5), ("B", 1.2, 1.4)]),
        {}, "phone 'B' 1.200-1.400 s lies outside the signal (0.000-1.000 s)", None),
    "truncated EMU bundle": (lambda t: _write(t / EMU.name, EMU.read_bytes()[:200000]), {},
                             "not valid JSON", None),
    "EMU bundle without its DBconfig": (lambda t: emu_copy(t, config=False), {},
                                        "without its database config", None),
    "EMU track shorter than the others": (lambda t: emu_copy(t, shorten_track), {},
                                          "different lengths", None),
    "EMU track cut inside a record": (
        lambda t: emu_copy(t, lambda b: shorten_track(b, cut=12)),
        {}, "not a whole number", None),
    "EMU track that is not base64": (
        lambda t: emu_copy(t, lambda b: b["ssffFiles"][1].update(data="@@@")), {},
        "not valid base64", None),
    "JSON that is no EMU bundle": (lambda t: _write(t / "x.json", b'{"a": 1}'), {},
                                   "not an EMU bundle", None),
    "truncated .pos (mid-frame)": (lambda t: _write(t / "x.pos", AG501.read_bytes()[:50000]),
                                   {}, "not a whole number of 448-byte frames", None),
    ".pos with a damaged header length": (
        lambda t: _write(t / "x.pos", AG501.read_bytes().replace(b"00000402", b"0000040x", 1)),
        {}, "header length", None),
    ".pos with a header only": (lambda t: _write(t / "x.pos", AG501.read_bytes()[:402]), {},
                                "no frames", None),
    "truncated MOCHA .ema (cut mid-line)": (
        lambda t: _write(t / "x.ema", MOCHA.read_bytes()[:100000]), {},
        "values, the first line 22", None),
    "headerless table of the wrong width": (
        lambda t: _write(t / "x.ema", b"0 1 2\n0.1 1 3\n"), {}, "MOCHA ASCII .ema has 22",
        None),
    "EST binary track cut short": (lambda t: _est_cut(t, 5000), {}, "EST track is truncated",
                                   None),
    "EST track cut inside its header": (lambda t: _est_cut(t, 120), {},
                                        "no EST_Header_End", None),
    "C3D cut in the parameter section (ezc3d would hang)": (lambda t: _c3d_cut(t, 700), {},
                                                            "parameter section", None),
    "C3D cut after its header (ezc3d would crash)": (lambda t: _c3d_cut(t, 520), {},
                                                     "truncated", None),
    "C3D cut in its data": (lambda t: _c3d_cut(t, 5000), {}, "C3D file is truncated", None),
    "random bytes named .mat": (
        lambda t: _write(t / "x.mat", np.random.default_rng(1).bytes(3000)), {},
        "not a recording format coartic reads", None),
    "a WAV named .pos": (lambda t: _write(t / "x.pos", (DATA / "mocha" / "fsew0_001.wav")
                                          .read_bytes()), {}, "an audio file", None),
    "a PNG": (lambda t: _write(t / "x.png", b"\x89PNG\r\n\x1a\n" + bytes(200)), {},
              "not a recording format", None),
    "a TextGrid given as the recording": (lambda t: _write(t / "x.TextGrid", textgrid_bytes()
                                                           .decode("latin-1").encode()), {},
                                          "a Praat TextGrid", None),
    "a .lab given as the recording": (lambda t: _write(t / "x.lab", b"0 0.1 sil\n"), {},
                                      "a label file", None),
    "prose text": (lambda t: _write(t / "notes.txt", b"Some notes about the session.\n"), {},
                   "not a recording format", None),
    "CSV with a row of mismatched length": (
        lambda t: _write(t / "x.csv", b"time,UL_z,LL_z\n0,1,2\n0.01,1\n"), {},
        "line 3 has 2 fields, the header 3", None),
    "CSV with a non-number": (lambda t: _write(t / "x.csv", b"time,LO\n0,1\n0.01,abc\n"), {},
                              "line 3, column 'LO': 'abc' is not a number", None),
    "CSV with uneven times": (
        lambda t: _write(t / "x.csv", b"time,LO\n0,1\n0.01,1\n0.05,1\n0.06,1\n"), {},
        "not evenly spaced", None),
    "CSV with a time going back": (lambda t: _write(t / "x.csv", b"t,LO\n0,1\n0.01,1\n0.0,1\n"
                                                    b"0.03,1\n"), {}, "does not increase",
                                   None),
    "CSV without time and rate": (lambda t: _write(t / "x.csv", b"UL_z,LL_z\n1,2\n1,2\n"), {},
                                  "no time column", None),
    "non-UTF-8 TextGrid beside a CSV": (
        lambda t: (csv_with_lab(t, "0 1 a\n"), (t / "r.lab").unlink(),
                   _write(t / "r.TextGrid", textgrid_bytes()))[0],
        {}, "not UTF-8 text", "r.TextGrid"),
    "labels entirely past the end": (lambda t: csv_with_lab(t, "0 0.5 sil\n1.2 1.5 a\n"), {},
                                     "lies outside the signal", "r.lab"),
    "overlapping labels": (lambda t: csv_with_lab(t, "0 0.5 sil\n0.4 0.8 a\n"), {},
                           "phones overlap: 'sil' 0.000-0.500 s and 'a' 0.400-0.800 s",
                           "r.lab"),
    "a label that ends before it starts": (lambda t: csv_with_lab(t, "0 0.5 sil\n0.8 0.6 a\n"),
                                           {}, "ends before it starts", "r.lab"),
    "a .lab line without times": (lambda t: csv_with_lab(t, "0 0.5 sil\nhello world\n"), {},
                                  "line 2: expected 'start end label'", "r.lab"),
    "labels JSON of the wrong kind": (
        lambda t: (csv_with_lab(t, ""), (t / "r.lab").unlink(),
                   _write(t / "r.labels.json", b'{"format": "coartic-preset"}'))[0],
        {}, "not a labels file", "r.labels.json"),
    "explicit labels file missing": (lambda t: csv_with_lab(t, "0 1 a\n"),
                                     {"labels": "nowhere.TextGrid"}, "labels file not found",
                                     "nowhere.TextGrid"),
    "no such recording": (lambda t: t / "missing.mat", {}, "no such file", None),
    "a folder": (lambda t: t, {}, "is a folder", None),
}


def _write(path: Path, data: bytes) -> Path:
    path.write_bytes(data)
    return path


def _est_cut(tmp: Path, n_bytes: int) -> Path:
    rows = np.loadtxt(MOCHA)
    hdr = (b"EST_File Track\nDataType binary\nByteOrder 01\nNumFrames 966\nNumChannels 20\n"
           b"EqualSpace 1\nBreaksPresent true\n"
           + b"".join(f"Channel_{i} c{i}\n".encode() for i in range(20)) + b"EST_Header_End\n")
    return _write(tmp / "x.ema", (hdr + rows.astype("<f4").tobytes())[:n_bytes])


def _c3d_cut(tmp: Path, n_bytes: int) -> Path:
    import ezc3d

    c = ezc3d.c3d()
    c["parameters"]["POINT"]["RATE"]["value"] = [100]
    c["parameters"]["POINT"]["LABELS"]["value"] = ("UL", "LL", "LC", "RC", "JAW")
    pts = np.ones((4, 5, 50))
    c["data"]["points"] = pts
    c.write(str(tmp / "full.c3d"))
    return _write(tmp / "x.c3d", (tmp / "full.c3d").read_bytes()[:n_bytes])


@pytest.mark.parametrize("name", list(CASES))
def test_broken_input_gets_one_clean_line(tmp_path, name):
    make, kwargs, fragment, named = CASES[name]
    path = make(tmp_path)
    if "labels" in kwargs:
        kwargs = {**kwargs, "labels": tmp_path / kwargs["labels"]}
    with pytest.raises(UserError) as info:
        load_recording(path, **kwargs)
    msg = str(info.value)
    assert fragment in msg
    assert "\n" not in msg and len(msg) < 400
    expected_file = path if named is None else tmp_path / named
    assert msg.startswith(f"{expected_file}: "), msg


def test_every_format_error_is_a_user_error():
    assert issubclass(FormatError, UserError)


def test_broken_files_through_inspect_exit_non_zero_without_traceback(tmp_path):
    folder = tmp_path / "corpus"
    folder.mkdir()
    paths = []
    for i, name in enumerate(["truncated .pos (mid-frame)", "EMU bundle without its DBconfig",
                              "C3D cut in the parameter section (ezc3d would hang)",
                              "random bytes named .mat"]):
        sub = folder / str(i)
        sub.mkdir()
        paths.append(str(CASES[name][0](sub)))
    code = ("import sys, argparse\nfrom cli.commands import inspect as m\n"
            "p = argparse.ArgumentParser(); m.add_arguments(p)\n"
            "sys.exit(m.run(p.parse_args(sys.argv[1:])))\n")
    out = subprocess.run([sys.executable, "-c", code, *paths, str(HPRC)], capture_output=True,
                         text=True, cwd=ROOT, timeout=60)
    assert out.returncode == 2
    errs = out.stderr.strip().splitlines()
    assert len(errs) == 4 and "Traceback" not in out.stderr
    for p, line in zip(paths, errs, strict=True):
        assert line.startswith(f"coartic inspect: {p}: ")
    assert str(HPRC) in out.stdout and "mview" in out.stdout  # the good one is still described
