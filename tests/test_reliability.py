"""Reliability: hostile, damaged and enormous inputs made from the bundled real files give one
clean line naming the file (never a traceback, a hang, a huge allocation or a leaked line of
another file), and paths in a session stay inside the session's folder tree."""

from __future__ import annotations

import base64
import json
import os
import shutil
import subprocess
import sys
import threading
from pathlib import Path

import numpy as np
import pytest
import scipy.io

from core.errors import FormatError, UserError
from core.jsonio import read_json_file
from core.labels import LabelMap
from core.loaders import load_recording, read_labels
from core.preset import Preset
from core.recording import file_checksum
from core.session import Session
from tests.paths import DATA, EMU, HPRC, MOCHA, ROOT, SESSIONS

AG501 = DATA / "ag501" / "0021.pos"
EMU_CFG = DATA / "emu_ema" / "ema_DBconfig.json"
PY = sys.executable


def _within(seconds: float, fn, *args, **kwargs):
    """Run ``fn`` in a thread; fail (instead of hanging the test run) if it blocks."""
    out: dict = {}

    def target():
        try:
            out["value"] = fn(*args, **kwargs)
        except BaseException as exc:  # noqa: BLE001 - handed back to the test
            out["error"] = exc

    t = threading.Thread(target=target, daemon=True)
    t.start()
    t.join(seconds)
    assert not t.is_alive(), f"{getattr(fn, '__name__', fn)} blocked for {seconds} s"
    if "error" in out:
        raise out["error"]
    return out.get("value")


def _clean(exc: BaseException, path: Path | str) -> str:
    msg = str(exc)
    assert isinstance(exc, UserError), repr(exc)
    assert "\n" not in msg and len(msg) < 500, msg
    assert msg.startswith(f"{path}: "), msg
    return msg


def _run_cli(*args: str, env: dict | None = None, timeout: float = 60
             ) -> subprocess.CompletedProcess:
    return subprocess.run([PY, "-m", "cli.main", *args], capture_output=True, cwd=ROOT,
                          timeout=timeout, env={**os.environ, **(env or {})})


# -- not regular files ---------------------------------------------------------------------------

def test_a_fifo_as_recording_is_refused_without_blocking(tmp_path):
    fifo = tmp_path / "rec.csv"
    os.mkfifo(fifo)
    with pytest.raises(UserError) as info:
        _within(10, load_recording, fifo)
    assert "FIFO" in _clean(info.value, fifo)


def test_a_session_pointing_at_dev_zero_or_a_fifo_does_not_hang(tmp_path, monkeypatch):
    s = Session.load(SESSIONS / "hprc.json")
    fifo = tmp_path / "pipe.mat"
    os.mkfifo(fifo)
    data = s.to_json()
    data["recordings"] = [dict(data["recordings"][0], path="/dev/zero"),
                          dict(data["recordings"][0], path="pipe.mat")]
    (tmp_path / "s.json").write_text(json.dumps(data))
    recs, problems = _within(20, Session.load(tmp_path / "s.json").load_recordings)
    assert recs == [] and len(problems) == 2
    assert "a device" in problems[0] and "FIFO" in problems[1]


def test_the_checksum_refuses_devices_and_fifos(tmp_path):
    fifo = tmp_path / "p"
    os.mkfifo(fifo)
    for p in ("/dev/zero", fifo, tmp_path):
        with pytest.raises(UserError):
            _within(10, file_checksum, p)
    assert file_checksum(HPRC) == file_checksum(HPRC)  # a regular file still works


def test_a_fifo_as_session_preset_or_labels_is_refused(tmp_path):
    fifo = tmp_path / "x.json"
    os.mkfifo(fifo)
    for fn in (Session.load, Preset.load, read_labels):
        with pytest.raises(UserError) as info:
            _within(10, fn, fifo)
        _clean(info.value, fifo)


# -- JSON limits ---------------------------------------------------------------------------------

def _demo_text() -> str:
    return (SESSIONS / "hprc.json").read_text()


_JSON_MUTATIONS = {
    "a 5000-digit integer": (lambda t: t.replace('"random_seed": 0', '"random_seed": '
                                                 + "9" * 5000, 1), "digits"),
    "a 400-digit integer": (lambda t: t.replace('"max_iter": 200', '"max_iter": ' + "1" * 400),
                            "digits"),
    "1e400": (lambda t: t.replace('"reg_lambda": 0.0', '"reg_lambda": 1e400'), "not finite"),
    "NaN": (lambda t: t.replace('"reg_lambda": 0.0', '"reg_lambda": NaN'), "NaN"),
    "-Infinity": (lambda t: t.replace('"reg_lambda": 0.0', '"reg_lambda": -Infinity'),
                  "Infinity"),
    "nested 100000 deep": (lambda t: t.replace('"extras"', '"deep": ' + "[" * 100000
                                               + "]" * 100000 + ', "extras"', 1)
                           if '"extras"' in t else t[:-2] + ', "deep": ' + "[" * 100000
                           + "]" * 100000 + "}\n", "nested"),
}


@pytest.mark.parametrize("name", list(_JSON_MUTATIONS))
@pytest.mark.parametrize("kind", ["session", "preset", "labels", "mapping"])
def test_json_limits_in_every_reader(tmp_path, name, kind):
    mutate, fragment = _JSON_MUTATIONS[name]
    if kind == "session":
        base, read = _demo_text(), Session.load
    elif kind == "preset":
        base = (SESSIONS / "demo_preset.json").read_text().replace(
            '"version": 1', '"version": 1, "random_seed": 0, "max_iter": 200, '
            '"reg_lambda": 0.0', 1)
        read = Preset.load
    elif kind == "labels":
        base = json.dumps({"format": "coartic-labels", "random_seed": 0, "max_iter": 200,
                           "reg_lambda": 0.0, "phones": [["sil", 0.0, 0.5]]})
        read = read_labels
    else:
        base = json.dumps({"format": "coartic-mapping", "random_seed": 0, "max_iter": 200,
                           "reg_lambda": 0.0, "channels": {}})
        read = lambda p: read_json_file(p, "mapping")  # noqa: E731 - the reader under test
    text = mutate(base)
    assert text != base
    path = tmp_path / f"x.{kind}.json"
    path.write_text(text)
    with pytest.raises(UserError) as info:
        read(path)
    assert fragment in _clean(info.value, path)


def test_a_latin1_byte_in_a_session_names_the_file_and_offset(tmp_path):
    raw = (SESSIONS / "hprc.json").read_bytes().replace(b'"extras"', b'"\xe9xtras"', 1)
    if raw == (SESSIONS / "hprc.json").read_bytes():
        raw = raw.replace(b'"settings"', b'"s\xe9ttings"', 1)
    path = tmp_path / "s.json"
    path.write_bytes(raw)
    with pytest.raises(FormatError) as info:
        Session.load(path)
    assert "not UTF-8 text (byte 0xe9 at offset" in _clean(info.value, path)


def test_a_session_over_the_size_limit_is_refused_before_parsing(tmp_path, monkeypatch):
    from core import jsonio

    monkeypatch.setattr(jsonio, "MAX_JSON_BYTES", 1000)
    with pytest.raises(FormatError, match="too large"):
        read_json_file(SESSIONS / "hprc.json", "session")


# -- field validation ----------------------------------------------------------------------------

def _session_with(tmp_path: Path, edit) -> Path:
    data = json.loads(_demo_text())
    edit(data)
    path = tmp_path / "s.json"
    path.write_text(json.dumps(data))
    return path


@pytest.mark.parametrize("entry, fragment", [
    ({"param": "q_bw", "lower": -1.0, "upper": 100.0}, "bounds[0].lower: q_bw = -1"),
    ({"param": "q_fw", "lower": 0.0, "upper": 100.0}, "bounds[0].lower: q_fw = 0"),
    ({"param": "k_R", "lower": 0.0, "upper": 2.0}, "bounds[0].upper: k_R = 2"),
    ({"param": "T", "lower": [1, 2], "upper": 3.0}, "bounds[0].lower must be a finite number"),
    ({"param": "T", "lower": -1.0, "upper": 1e300}, "bounds[0].upper: T = 1e+300"),
    ({"param": "q_bw", "lower": 1.0, "upper": 10.0, "trust": 0.5}, "bounds[0].trust of q_bw"),
    ({"param": "T", "lower": -1.0, "upper": 1.0, "trust": 1e300}, "bounds[0].trust must be"),
])
def test_bounds_entries_are_validated_with_the_field_named(tmp_path, entry, fragment):
    def edit(d):
        d["bounds"] = [{"phoneme": "*", "channel": "*", "free": True, **entry}]

    path = _session_with(tmp_path, edit)
    with pytest.raises(FormatError) as info:
        Session.load(path)
    assert fragment in _clean(info.value, path)


def test_absurd_preset_values_are_refused_with_the_field_named(tmp_path):
    data = json.loads((SESSIONS / "demo_preset.json").read_text())
    ph = next(iter(data["phonemes"]))
    ch = next(iter(data["phonemes"][ph]))
    data["phonemes"][ph][ch]["T"] = 1e308
    path = tmp_path / "p.json"
    path.write_text(json.dumps(data))
    with pytest.raises(FormatError) as info:
        Preset.load(path)
    assert f"phonemes.{ph}.{ch}.T = 1e+308 is absurdly large" in _clean(info.value, path)


@pytest.mark.parametrize("rest", [[1, 2], "sil", [None]])
def test_rest_labels_that_are_not_strings_are_refused_at_read_time(tmp_path, rest):
    data = json.loads((SESSIONS / "demo_preset.json").read_text())
    data["label_map"] = {"groups": {}, "strip_stress": True, "rest_labels": rest}
    path = tmp_path / "p.json"
    path.write_text(json.dumps(data))
    with pytest.raises(FormatError) as info:
        Preset.load(path)
    assert "label_map.rest_labels must be a list of label strings" in _clean(info.value, path)
    with pytest.raises(ValueError, match="strip_stress"):
        LabelMap.from_json({"groups": {}, "strip_stress": "no"})


# -- sampling rates ------------------------------------------------------------------------------

def _hprc_with_rate(tmp_path: Path, rate: float) -> Path:
    mat = scipy.io.loadmat(str(HPRC), squeeze_me=False)
    var = next(k for k in mat if not k.startswith("__"))
    recs = mat[var]
    for r in recs.reshape(-1)[1:3]:
        r["SRATE"] = np.array([[rate]])
    out = tmp_path / "x.mat"
    scipy.io.savemat(str(out), {var: recs})
    return out


def _pos_with_rate(tmp_path: Path, rate: bytes) -> Path:
    raw = AG501.read_bytes()
    old = b"SamplingFrequencyHz=250"
    new = b"SamplingFrequencyHz=" + rate
    new = new + b" " * (len(old) - len(new)) if len(new) < len(old) else new
    assert len(new) == len(old)
    out = tmp_path / "x.pos"
    out.write_bytes(raw.replace(old, new, 1))
    return out


def _emu_with_rate(tmp_path: Path, rate: bytes) -> Path:
    bundle = json.loads(EMU.read_text())
    for f in bundle["ssffFiles"]:
        raw = base64.b64decode(f["data"])
        f["data"] = base64.b64encode(raw.replace(b"Record_Freq 200.0",
                                                 b"Record_Freq " + rate, 1)).decode()
    out = tmp_path / EMU.name
    out.write_text(json.dumps(bundle))
    shutil.copy(EMU_CFG, tmp_path)
    return out


def _csv_with_rate(tmp_path: Path, rate: str) -> Path:
    rows = np.loadtxt(MOCHA)[:50, 2:4]
    out = tmp_path / "x.csv"
    out.write_text(f"# rate = {rate}\nUL_x,UL_y\n" + "".join(f"{a},{b}\n" for a, b in rows))
    return out


def _c3d_with_rate(tmp_path: Path, rate: float) -> Path:
    import ezc3d  # synthetic: no C3D recording is bundled

    c = ezc3d.c3d()
    c["parameters"]["POINT"]["RATE"]["value"] = [rate]
    c["parameters"]["POINT"]["LABELS"]["value"] = ("UL", "LL")
    c["data"]["points"] = np.ones((4, 2, 20))
    out = tmp_path / "x.c3d"
    c.write(str(out))
    return out


@pytest.mark.parametrize("make", [
    lambda t: _hprc_with_rate(t, float("inf")), lambda t: _hprc_with_rate(t, float("nan")),
    lambda t: _hprc_with_rate(t, 0.0), lambda t: _hprc_with_rate(t, -100.0),
    lambda t: _pos_with_rate(t, b"inf"), lambda t: _pos_with_rate(t, b"nan"),
    lambda t: _pos_with_rate(t, b"0"), lambda t: _pos_with_rate(t, b"-25"),
    lambda t: _emu_with_rate(t, b"0.0"), lambda t: _emu_with_rate(t, b"inf"),
    lambda t: _emu_with_rate(t, b"nan"), lambda t: _emu_with_rate(t, b"-200"),
    lambda t: _csv_with_rate(t, "inf"), lambda t: _csv_with_rate(t, "nan"),
    lambda t: _csv_with_rate(t, "0"),
    lambda t: _c3d_with_rate(t, float("inf")), lambda t: _c3d_with_rate(t, -5.0),
], ids=["mview-inf", "mview-nan", "mview-0", "mview-neg", "pos-inf", "pos-nan", "pos-0",
        "pos-neg", "emu-0", "emu-inf", "emu-nan", "emu-neg", "csv-inf", "csv-nan", "csv-0",
        "c3d-inf", "c3d-neg"])
def test_bad_sampling_rates_are_refused_in_every_reader(tmp_path, make):
    path = make(tmp_path)
    with pytest.raises(UserError) as info:
        load_recording(path)
    msg = _clean(info.value, path)
    assert "finite positive number of Hz" in msg or "not a number" in msg, msg


# -- misreadings and sizes -----------------------------------------------------------------------

def test_a_one_sample_mview_signal_is_refused(tmp_path):
    mat = scipy.io.loadmat(str(HPRC), squeeze_me=False)
    var = next(k for k in mat if not k.startswith("__"))
    recs = mat[var]
    for r in recs.reshape(-1):
        sig = np.asarray(r["SIGNAL"])
        if sig.ndim == 2 and sig.shape[0] > 1 and float(np.asarray(r["SRATE"]).item()) < 4000:
            r["SIGNAL"] = sig[:1]
    out = tmp_path / "x.mat"
    scipy.io.savemat(str(out), {var: recs})
    with pytest.raises(UserError) as info:
        load_recording(out)
    assert "at least 2 frames" in _clean(info.value, out)


def _c3d_param_positions(data: bytes) -> dict[tuple[str, str], int]:
    """Byte positions of the (group, parameter) entries of a little-endian C3D file."""
    pos = (data[0] - 1) * 512 + 4
    groups, out = {}, {}
    while True:
        nchar, gid = (int(v) for v in np.frombuffer(data[pos:pos + 2], dtype=np.int8))
        if nchar == 0:
            break
        name = data[pos + 2:pos + 2 + abs(nchar)].decode()
        if gid < 0:
            groups[-gid] = name
        else:
            out[(groups.get(gid, "?"), name)] = pos
        off = int(np.frombuffer(data[pos + 2 + abs(nchar):pos + 4 + abs(nchar)], "<i2")[0])
        if off == 0:
            break
        pos = pos + 2 + abs(nchar) + off
    return out


@pytest.mark.parametrize("target", ["dims", "used", "frames"])
def test_a_c3d_with_corrupted_parameters_is_refused_before_ezc3d(tmp_path, target):
    src = _c3d_with_rate(tmp_path, 100.0)
    data = bytearray(src.read_bytes())
    where = _c3d_param_positions(bytes(data))
    if target == "dims":
        pos = where[("POINT", "LABELS")]
        at = pos + 2 + len("LABELS") + 2 + 2  # nchar, id, name, offset, type, ndims
        data[at] = data[at + 1] = 255  # 255 x 255 labels in a few bytes
    else:
        key = ("POINT", "USED" if target == "used" else "FRAMES")
        pos = where[key]
        at = pos + 2 + len(key[1]) + 2 + 2  # the value of a scalar int16 parameter
        data[at:at + 2] = (30000).to_bytes(2, "little")
    bad = tmp_path / "bad.c3d"
    bad.write_bytes(bytes(data))
    with pytest.raises(UserError) as info:
        _within(20, load_recording, bad)
    assert "C3D" in _clean(info.value, bad)


def test_an_est_track_of_twelve_minutes_in_float32_loads(tmp_path):
    rows = np.loadtxt(MOCHA)[:, 2:22]
    n = 500 * 720  # 12 minutes at 500 Hz: float32 time stamps are no longer evenly spaced
    data = np.tile(rows, (n // len(rows) + 1, 1))[:n]
    t = (np.arange(n) / 500.0).astype(np.float32)
    frames = np.column_stack([t, np.ones(n, np.float32), data.astype(np.float32)])
    hdr = (b"EST_File Track\nDataType binary\nByteOrder 01\nNumFrames %d\nNumChannels 20\n"
           b"EqualSpace 1\nBreaksPresent true\n" % n
           + b"".join(f"Channel_{i} c{i}\n".encode() for i in range(20)) + b"EST_Header_End\n")
    out = tmp_path / "long.ema"
    out.write_bytes(hdr + frames.astype("<f4").tobytes())
    rec = load_recording(out)
    assert rec.rate == 500.0 and rec.n_frames == n


def test_the_csv_fast_path_reads_what_the_careful_reader_reads(tmp_path, monkeypatch):
    from core.loaders import delimited

    rows = np.loadtxt(MOCHA)[:, 2:8]
    t = np.arange(len(rows)) / 500.0
    body = "".join(f"{a:.4f}," + ",".join(f"{v:g}" for v in r) + "\n"
                   for a, r in zip(t, rows, strict=True))
    path = tmp_path / "x.csv"
    path.write_text("# from MOCHA\ntime,UL_x,UL_y,LL_x,LL_y,JW_x,JW_y\n" + body)
    monkeypatch.setattr(delimited, "_HEAD_BYTES", 512)  # force the numpy path on a small file
    fast = load_recording(path)
    monkeypatch.setattr(delimited, "_HEAD_BYTES", 1 << 30)
    slow = load_recording(path)
    assert fast.rate == slow.rate == 500.0
    for k in slow.sensors:
        np.testing.assert_array_equal(fast.sensors[k], slow.sensors[k])
    # a missing cell: the careful reader takes over (NaN), a non-number is named
    path.write_text("time,UL_x\n0,1\n0.002,\n0.004,3\n" + "".join(
        f"{0.006 + i * 0.002:.3f},{i}\n" for i in range(400)))
    monkeypatch.setattr(delimited, "_HEAD_BYTES", 64)
    rec = load_recording(path)
    assert np.isnan(rec.sensors["UL"][1, 0])


# -- file names ----------------------------------------------------------------------------------

def test_a_255_byte_file_name_loads_although_no_sidecar_name_fits(tmp_path):
    name = "r" * (255 - len(".ema")) + ".ema"
    shutil.copy(MOCHA, tmp_path / name)
    rec = load_recording(tmp_path / name)
    assert rec.n_frames > 0


def test_an_over_long_path_is_a_clean_error(tmp_path):
    long = tmp_path / ("d" * 300) / "x.mat"
    with pytest.raises(UserError) as info:
        load_recording(long)
    _clean(info.value, long)
    with pytest.raises(UserError):
        Session.load(tmp_path / ("s" * 300 + ".json"))


def test_a_non_utf8_file_name_prints_under_a_strict_utf8_locale(tmp_path):
    name = os.fsdecode(b"caf\xe9.ema")
    shutil.copy(MOCHA, os.path.join(os.fsencode(tmp_path), b"caf\xe9.ema"))
    env = {"PYTHONIOENCODING": "utf-8:strict", "LC_ALL": "C.UTF-8", "PYTHONUTF8": "0"}
    ok = _run_cli("inspect", str(tmp_path / name), env=env)
    assert ok.returncode == 0 and b"Traceback" not in ok.stderr, ok.stderr
    assert b"caf\\udce9.ema" in ok.stdout or b"caf\\xe9.ema" in ok.stdout
    broken = tmp_path / os.fsdecode(b"x\xff.csv")
    broken.write_bytes(b"time,LO\n0,1\n0.01,abc\n")
    bad = _run_cli("inspect", str(broken), env=env)
    assert bad.returncode == 2 and b"Traceback" not in bad.stderr, bad.stderr


# -- paths in a session --------------------------------------------------------------------------

@pytest.mark.parametrize("where", ["../../../../../../../../etc/passwd", "/etc/passwd"])
def test_a_session_path_to_a_file_that_is_no_recording_is_never_quoted(tmp_path, where):
    path = _session_with(tmp_path, lambda d: d["recordings"][0].update(path=where, sha256=None))
    recs, problems = Session.load(path).load_recordings()
    passwd = Path("/etc/passwd").read_text().splitlines()
    assert recs == [] and len(problems) == 1 and "passwd" in problems[0]
    assert not any(line[:12] in problems[0] for line in passwd if len(line) >= 12)


def test_labels_that_are_no_labels_file_are_named_and_never_quoted(tmp_path):
    path = _session_with(tmp_path, lambda d: d["recordings"][0].update(
        path=str(HPRC), labels="/etc/hostname"))
    recs, problems = Session.load(path).load_recordings()
    hostname = Path("/etc/hostname").read_text().strip()
    assert recs == [] and len(problems) == 1 and "hostname" in problems[0]
    assert not hostname or f"{hostname}" not in problems[0].replace("/etc/hostname", "")


def test_a_symbolic_link_to_a_recording_elsewhere_follows_its_target(tmp_path):
    outside = tmp_path / "outside"
    outside.mkdir()
    shutil.copy(MOCHA, outside / MOCHA.name)
    shutil.copy(MOCHA.with_suffix(".lab"), outside / MOCHA.with_suffix(".lab").name)
    inside = tmp_path / "work"
    inside.mkdir()
    os.symlink(outside / MOCHA.name, inside / "link.ema")
    s = Session.new()
    s.path = inside / "s.json"
    s.add_recording(inside / "link.ema")
    s.save()
    recs, problems = Session.load(inside / "s.json").load_recordings()
    assert problems == [] and recs[0].phones
    with open(outside / MOCHA.name, "a") as fh:  # the target changes: flagged
        fh.write("\n")
    recs, problems = Session.load(inside / "s.json").load_recordings()
    assert recs == [] and "changed" in problems[0]


# -- EMU database config -------------------------------------------------------------------------

def test_emu_takes_its_own_databases_config(tmp_path):
    db = tmp_path / "ema_emuDB"
    bndl = db / "0000_ses" / "x_bndl"
    bndl.mkdir(parents=True)
    shutil.copy(EMU, bndl / EMU.name)
    shutil.copy(EMU_CFG, db / "ema_DBconfig.json")
    (db / "0000_ses" / "other_DBconfig.json").write_text("{}")  # nearer, but not its own
    rec = load_recording(bndl / EMU.name)
    assert rec.meta["dbconfig"].endswith("ema_emuDB/ema_DBconfig.json")


def test_emu_refuses_to_guess_between_several_configs(tmp_path):
    shutil.copy(EMU, tmp_path / EMU.name)
    shutil.copy(EMU_CFG, tmp_path / "ema_DBconfig.json")
    shutil.copy(EMU_CFG, tmp_path / "other_DBconfig.json")
    with pytest.raises(UserError) as info:
        load_recording(tmp_path / EMU.name)
    assert "several EMU database configs" in _clean(info.value, tmp_path / EMU.name)


# -- writes --------------------------------------------------------------------------------------

def test_export_into_a_missing_folder_is_refused_and_creates_nothing(tmp_path):
    out = tmp_path / "nowhere" / "p.json"
    r = _run_cli("export", str(SESSIONS / "hprc.json"), "--out", str(out))
    assert r.returncode == 2 and b"does not exist" in r.stderr and b"Traceback" not in r.stderr
    assert not out.parent.exists()


def test_writes_keep_the_permissions_and_leave_no_temporary(tmp_path):
    from core.files import atomic_write

    target = tmp_path / "t.csv"
    target.write_text("old\n")
    os.chmod(target, 0o640)
    with atomic_write(target) as fh:
        fh.write("new\n")
    assert target.read_text() == "new\n" and (target.stat().st_mode & 0o777) == 0o640
    with pytest.raises(RuntimeError), atomic_write(target) as fh:
        fh.write("half")
        raise RuntimeError("interrupted")
    assert target.read_text() == "new\n"
    assert [p.name for p in tmp_path.iterdir()] == ["t.csv"]


@pytest.mark.parametrize("frames, channels", [(966, 10**9), (10**12, 20)])
def test_an_est_header_announcing_absurd_sizes_is_refused_before_allocating(tmp_path, frames,
                                                                            channels):
    rows = np.loadtxt(MOCHA)
    hdr = (f"EST_File Track\nDataType binary\nByteOrder 01\nNumFrames {frames}\n"
           f"NumChannels {channels}\nEqualSpace 1\nBreaksPresent true\n".encode()
           + b"".join(f"Channel_{i} c{i}\n".encode() for i in range(20)) + b"EST_Header_End\n")
    out = tmp_path / "x.ema"
    out.write_bytes(hdr + rows.astype("<f4").tobytes())
    with pytest.raises(UserError) as info:
        _within(10, load_recording, out)
    assert "does not fit a file of" in _clean(info.value, out)


def test_a_nul_character_in_a_session_path_is_refused(tmp_path):
    path = _session_with(tmp_path, lambda d: d["recordings"][0].update(path="a\u0000b.mat"))
    with pytest.raises(FormatError) as info:
        Session.load(path)
    assert "recordings[0].path is not a usable path" in _clean(info.value, path)


def test_writing_a_name_too_long_is_a_clean_error(tmp_path):
    from core.files import atomic_write

    target = tmp_path / ("n" * 300 + ".csv")
    with pytest.raises(UserError, match="too long"), atomic_write(target) as fh:
        fh.write("x")
    assert list(tmp_path.iterdir()) == []
    s = Session.load(SESSIONS / "hprc.json")
    with pytest.raises(UserError, match="too long"):
        s.save(tmp_path / ("s" * 300 + ".json"))
