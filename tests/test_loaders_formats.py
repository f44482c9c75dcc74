"""Every supported format loads into the same Recording with the mapped channels.

Formats with no real sample here are written in tmp_path from the real recordings: MOCHA's
data as EST tracks (ascii, binary in both byte orders, per the EST format), HPRC's sensors
as C3D markers (through ezc3d) and as CSV/TSV with a TextGrid (praatio) or .lab beside.
"""

from __future__ import annotations

import json
import shutil
from pathlib import Path

import numpy as np
import pytest

from core.errors import UserError
from core.labels import LabelMap
from core.loaders import FORMATS, detect_format, load_recording, read_labels
from core.mapping import BUILTIN_MAPPINGS, ChannelMapping, ChannelSpec, resolve_mapping
from core.recording import Segment
from tests.paths import HPRC, MOCHA

MOCHA_NAMES = ("ui_x li_x ul_x ll_x tt_x ui_y li_y ul_y ll_y tt_y tb_x td_x v_x * bn_x tb_y "
               "td_y v_y * bn_y").split()


@pytest.fixture(scope="module")
def mocha():
    return load_recording(MOCHA)


@pytest.fixture(scope="module")
def hprc():
    return load_recording(HPRC)


def est_header(kind: str, n: int, order: str | None = None) -> bytes:
    lines = ["EST_File Track", f"DataType {kind}"]
    if order:
        lines.append(f"ByteOrder {order}")
    lines += [f"NumFrames {n}", f"NumChannels {len(MOCHA_NAMES)}", "NumAuxChannels 0",
              "EqualSpace 1", "BreaksPresent true", "CommentChar ;", ""]
    lines += [f"Channel_{i} {c}" for i, c in enumerate(MOCHA_NAMES)]
    lines.append("EST_Header_End")
    return ("\n".join(lines) + "\n").encode("ascii")


def write_est(path: Path, rows: np.ndarray, kind: str, big: bool = False) -> Path:
    if kind == "ascii":
        body = "".join(f"{r[0]:f}\t{int(r[1])} \t" + " ".join(f"{v:f}" for v in r[2:]) + " \n"
                       for r in rows).encode("ascii")
        path.write_bytes(est_header("ascii", len(rows)) + body)
    else:
        dt = ">f4" if big else "<f4"
        path.write_bytes(est_header("binary", len(rows), "10" if big else "01")
                         + rows.astype(dt).tobytes())
    return path


def copy_lab(tmp: Path, stem: str) -> None:
    shutil.copy(MOCHA.with_suffix(".lab"), tmp / f"{stem}.lab")


# -- EST ---------------------------------------------------------------------------------------

@pytest.mark.parametrize("kind,big", [("ascii", False), ("binary", False), ("binary", True)])
def test_est_tracks_of_mocha_data_match_the_ascii_conversion(tmp_path, mocha, kind, big):
    rows = np.loadtxt(MOCHA)
    path = write_est(tmp_path / "fsew0_001.ema", rows, kind, big)
    copy_lab(tmp_path, "fsew0_001")
    assert detect_format(path) == "est"
    rec = load_recording(path)
    assert rec.format == "est" and rec.source == "mocha" and rec.mapping.name == "mocha"
    assert rec.n_frames == 966 and rec.rate == 500.0
    assert rec.sensors.keys() == mocha.sensors.keys()
    tol = 1e-6 if kind == "ascii" else 1e-4
    for c, a in mocha.channels.items():
        np.testing.assert_allclose(rec.channels[c], a, atol=tol)
    assert [p.label for p in rec.phones] == [p.label for p in mocha.phones]
    assert rec.audio is None  # no .wav beside it in tmp_path


def test_est_breaks_become_missing_samples(tmp_path):
    rows = np.loadtxt(MOCHA)
    rows[100:110, 1] = 0  # break flag: no data in these frames
    rec = load_recording(write_est(tmp_path / "b.ema", rows, "binary"))
    for a in rec.channels.values():
        assert np.isnan(a[100:110]).all() and np.isfinite(a[:100]).all()
    assert any("10 frames are breaks" in w for w in rec.warnings)


def test_est_track_with_other_channel_names_is_generic(tmp_path):
    n = 50
    t = np.arange(n) / 100
    rows = np.column_stack([t, np.ones(n), 5 + np.sin(t), -10 + np.cos(t), 3 * t])
    hdr = ("EST_File Track\nDataType ascii\nNumFrames 50\nNumChannels 3\nEqualSpace 1\n"
           "BreaksPresent true\nChannel_0 UL_x\nChannel_1 UL_z\nChannel_2 LL_z\n"
           "EST_Header_End\n")
    body = "".join(" ".join(f"{v:f}" for v in r) + "\n" for r in rows)
    (tmp_path / "g.est").write_text(hdr + body)
    rec = load_recording(tmp_path / "g.est")
    assert rec.source == "generic" and rec.rate == 100.0
    assert rec.sensor_axes == {"UL": ("x", "z"), "LL": ("z",)}
    np.testing.assert_allclose(rec.channels["LO"], rows[:, 3] - rows[:, 4], atol=1e-6)
    assert "JO" not in rec.channels and any("JAW" in w for w in rec.warnings)


# -- C3D ---------------------------------------------------------------------------------------

def write_c3d(path: Path, markers: dict[str, np.ndarray], rate: float,
              missing: slice | None = None) -> Path:
    import ezc3d

    c = ezc3d.c3d()
    c["parameters"]["POINT"]["RATE"]["value"] = [rate]
    c["parameters"]["POINT"]["LABELS"]["value"] = tuple(markers)
    n = next(iter(markers.values())).shape[0]
    pts = np.ones((4, len(markers), n))
    for j, a in enumerate(markers.values()):
        pts[:3, j, :] = a.T
    if missing is not None:
        pts[:3, 0, missing] = np.nan
    c["data"]["points"] = pts
    c.write(str(path))
    return path


def write_textgrid(path: Path, phones: list[Segment], words: list[Segment], end: float
                   ) -> Path:
    from praatio.data_classes.interval_tier import IntervalTier
    from praatio.data_classes.textgrid import Textgrid

    tg = Textgrid()
    tg.addTier(IntervalTier("words", [(w.start, w.end, w.label) for w in words], 0, end))
    tg.addTier(IntervalTier("phones", [(p.start, p.end, p.label) for p in phones], 0, end))
    tg.save(str(path), format="long_textgrid", includeBlankSpaces=True)
    return path


def test_c3d_markers_are_sensors_and_map_to_channels(tmp_path, hprc):
    markers = {k: hprc.sensors[k] for k in ("UL", "LL", "ML", "JAW")}
    path = write_c3d(tmp_path / "take.c3d", markers, 100.0, missing=slice(50, 53))
    write_textgrid(tmp_path / "take.TextGrid", hprc.phones, hprc.words, hprc.end)
    assert detect_format(path) == "c3d"
    rec = load_recording(path)
    assert rec.format == "c3d" and rec.rate == 100.0 and rec.n_frames == 262
    assert set(rec.sensors) == {"UL", "LL", "ML", "JAW"}
    # default mapping: the generic one (mouth corners LC/RC for LW, which are absent)
    assert rec.mapping.name == "generic" and "LW" not in rec.channels
    assert any("LC" in w and "LW" in w for w in rec.warnings)
    lo = rec.channels["LO"]
    assert np.isnan(lo[50:53]).all() and rec.valid("LO").sum() == 259
    keep = np.isfinite(lo)
    np.testing.assert_allclose(lo[keep], hprc.channels["LO"][keep], atol=1e-4)
    # the TextGrid beside it gives phones and words; the /b/ closure reads as in the .mat
    assert rec.labels_path == tmp_path / "take.TextGrid"
    # (praatio fills the tier out to the signal's end with an empty interval: a pause)
    assert [p.label for p in rec.phones] == [p.label for p in hprc.phones] + [""]
    assert len(rec.words) == 11
    b = next(p for p in rec.phones if p.label == "B")
    assert np.nanmin(lo[rec.frames_in(b)]) == pytest.approx(17.5, abs=0.05)
    # the source's own mapping gives the lip width too
    assert "LW" in load_recording(path, mapping="hprc").channels


def test_c3d_subject_prefix_and_lip_corners(tmp_path):
    n = 40
    t = np.arange(n) / 50
    z = np.zeros(n)
    markers = {"S1:UL": np.column_stack([z + 10, z, 5 + np.sin(t)]),
               "S1:LL": np.column_stack([z + 9, z, -5 - np.sin(t)]),
               "S1:LC": np.column_stack([z, z + 25 + t, z]),
               "S1:RC": np.column_stack([z, z - 25 - t, z])}
    rec = load_recording(write_c3d(tmp_path / "m.c3d", markers, 50.0))
    assert set(rec.sensors) == {"UL", "LL", "LC", "RC"}
    np.testing.assert_allclose(rec.channels["LW"], 50 + 2 * t, atol=1e-4)
    np.testing.assert_allclose(rec.channels["LO"], 10 + 2 * np.sin(t), atol=1e-4)
    assert rec.phones == [] and rec.rate == 50.0


# -- CSV / TSV ---------------------------------------------------------------------------------

def hprc_table(hprc, delim: str, time: bool = True, nan_at: int | None = None) -> str:
    names = ["UL", "LL", "ML", "JAW"]
    head = (["time_s"] if time else []) + [f"{s}_{a}" for s in names for a in "xyz"]
    lines = [delim.join(head)]
    for i in range(hprc.n_frames):
        vals = ([f"{hprc.times[i]:.3f}"] if time else []) + [
            f"{hprc.sensors[s][i, k]:.5f}" for s in names for k in range(3)]
        if nan_at is not None and i == nan_at:
            vals[-1] = ""
        lines.append(delim.join(vals))
    return "\n".join(lines) + "\n"


def test_csv_with_a_textgrid_beside_it(tmp_path, hprc):
    path = tmp_path / "f01.csv"
    path.write_text(hprc_table(hprc, ",", nan_at=7))
    write_textgrid(tmp_path / "f01.TextGrid", hprc.phones, hprc.words, hprc.end)
    assert detect_format(path) == "csv"
    rec = load_recording(path, mapping="hprc")
    assert rec.format == "csv" and rec.rate == 100.0 and rec.n_frames == 262
    for c in hprc.channels:
        np.testing.assert_allclose(rec.channels[c][np.isfinite(rec.channels[c])],
                                   hprc.channels[c][np.isfinite(rec.channels[c])], atol=1e-4)
    assert np.isnan(rec.channels["JO"][7]) and np.isfinite(rec.channels["LO"][7])
    assert len(rec.phones) == 30 and rec.phones[3].label == "B" and rec.phones[-1].label == ""
    # rest: the pauses 'sp' and the empty interval, i.e. every frame before 0.2 s or after
    # the last phone's start (the .mat's own labels leave out the frame at 2.61 s)
    t = rec.times
    rest_frames = (t < 0.2) | (t >= hprc.phones[-1].start)
    assert rec.rest["LO"] == pytest.approx(np.median(rec.channels["LO"][rest_frames]))


def test_tsv_without_time_column_needs_the_rate_and_reads_a_lab(tmp_path, hprc):
    path = tmp_path / "f01.tsv"
    path.write_text(hprc_table(hprc, "\t", time=False))
    (tmp_path / "f01.lab").write_text(
        "".join(f"{p.start:.6f} {p.end:.6f} {p.label}\n" for p in hprc.phones))
    with pytest.raises(UserError, match="no time column"):
        load_recording(path)
    rec = load_recording(path, rate=100, mapping="hprc")
    assert rec.rate == 100.0 and rec.n_frames == 262 and len(rec.phones) == 29
    # a '# rate = ...' comment line works as well
    path.write_text("# rate = 100 Hz\n" + hprc_table(hprc, "\t", time=False))
    assert load_recording(path).rate == 100.0


def test_csv_with_channel_columns_and_units_round_trips_trajectories(tmp_path):
    t = np.arange(0, 1, 0.005)
    lo = 20 + 5 * np.sin(2 * np.pi * t)
    rows = "\n".join(f"{a:.3f},{b:.4f},{c:.4f}" for a, b, c in zip(t, lo, lo / 10, strict=True))
    (tmp_path / "traj.csv").write_text("time_s,LO_mm,ULP (cm)\n" + rows + "\n")
    rec = load_recording(tmp_path / "traj.csv")
    assert rec.source == "csv" and list(rec.channels) == ["LO", "ULP"]
    assert rec.rate == 200.0
    np.testing.assert_allclose(rec.channels["LO"], lo, atol=1e-4)
    np.testing.assert_allclose(rec.channels["ULP"], lo, atol=1e-3)  # cm -> mm
    assert rec.warnings == ["rest: no rest segments (silence/pause labels) for LO, ULP; rest "
                            "value = median over the whole recording"]


def test_time_in_ms_and_a_nonzero_start(tmp_path):
    t = 1000 + np.arange(20) * 4.0  # ms, 250 Hz from 1 s
    (tmp_path / "a.csv").write_text("time_ms;LO\n" + "\n".join(f"{v};{i}" for i, v in
                                                                enumerate(t)) + "\n")
    rec = load_recording(tmp_path / "a.csv")
    assert rec.rate == 250.0 and rec.t0 == pytest.approx(1.0)
    assert rec.times[-1] == pytest.approx(1.076)


# -- labels --------------------------------------------------------------------------------------

def test_lab_variants(tmp_path):
    (tmp_path / "a.lab").write_text("0 0.25 sil\n0.25 0.3 p\n0.3 0.5 a\n")
    (tmp_path / "htk.lab").write_text("0 2500000 sil\n2500000 3000000 p\n3000000 5000000 a\n")
    (tmp_path / "xw.lab").write_text("signal x\nnfields 1\n#\n0.25 121 sil\n0.3 121 p\n"
                                     "0.5 121 a\n")
    want = [Segment("sil", 0, 0.25), Segment("p", 0.25, 0.3), Segment("a", 0.3, 0.5)]
    for name in ("a.lab", "htk.lab", "xw.lab"):
        got = read_labels(tmp_path / name).phones
        assert [s.label for s in got] == [s.label for s in want], name
        np.testing.assert_allclose([(s.start, s.end) for s in got],
                                   [(s.start, s.end) for s in want], atol=1e-9)


def test_explicit_labels_replace_the_recordings_own(tmp_path, hprc):
    side = tmp_path / "mine.labels.json"
    side.write_text(json.dumps({"format": "coartic-labels", "version": 1,
                                "phones": [{"label": "sp", "start": 0, "end": 0.25},
                                           {"label": "B", "start": 0.25, "end": 0.4}]}))
    rec = load_recording(HPRC, labels=side)
    assert [p.label for p in rec.phones] == ["sp", "B"] and rec.labels_path == side
    assert len(rec.words) == 10  # the file has no words: the recording's stay


def test_textgrid_empty_intervals_are_kept_as_pauses(tmp_path):
    from praatio.data_classes.interval_tier import IntervalTier
    from praatio.data_classes.textgrid import Textgrid

    tg = Textgrid()
    tg.addTier(IntervalTier("phones", [(0.1, 0.2, "a"), (0.3, 0.4, "b")], 0, 0.5))
    tg.save(str(tmp_path / "x.TextGrid"), format="short_textgrid", includeBlankSpaces=True)
    phones = read_labels(tmp_path / "x.TextGrid").phones
    assert [p.label for p in phones] == ["", "a", "", "b", ""]
    assert LabelMap()(phones[0].label) == "#"


def test_segments_partly_outside_or_empty_get_named_warnings(tmp_path):
    t = np.arange(100) / 100
    (tmp_path / "r.csv").write_text("time,LO\n" + "".join(f"{v:.2f},{v}\n" for v in t))
    (tmp_path / "r.lab").write_text("-0.1 0.2 sil\n0.2 0.2 x\n0.2 0.5 a\n0.5 1.4 sil\n")
    rec = load_recording(tmp_path / "r.csv")
    assert rec.phones == [Segment("sil", 0.0, 0.2), Segment("a", 0.2, 0.5),
                          Segment("sil", 0.5, 1.0)]
    text = "\n".join(rec.warnings)
    assert "starts before the signal" in text and "runs past the end" in text
    assert "dropped 1 empty (zero-length) phone(s): 'x' at 0.200 s" in text
    assert all(w.startswith("r.lab: ") for w in rec.warnings if "phone" in w)


# -- mappings --------------------------------------------------------------------------------

def test_builtin_mappings_round_trip_through_json():
    for name, m in BUILTIN_MAPPINGS.items():
        again = ChannelMapping.from_json(json.loads(json.dumps(m.to_json())))
        assert again.to_json() == m.to_json(), name
    assert BUILTIN_MAPPINGS["hprc"].to_json()["channels"]["LO"] == {
        "sensor": "UL", "axis": "z", "minus": {"sensor": "LL", "axis": "z"}}
    assert BUILTIN_MAPPINGS["emu"].channels["ULP"] == ChannelSpec("UL", "y", sign=-1)
    assert BUILTIN_MAPPINGS["ag501"].aliases["UL"] == "CH6"
    assert set(FORMATS) == {"mview", "emu", "mocha-ascii", "est", "ag50x", "c3d", "csv"}


def test_mapping_is_stored_and_reloaded_like_a_session_would(hprc):
    stored = json.loads(json.dumps(hprc.mapping.to_json()))
    stored["channels"]["JO"]["sign"] = 1  # the user flips a sign
    rec = load_recording(HPRC, mapping=stored)
    np.testing.assert_allclose(rec.channels["JO"], -hprc.channels["JO"])
    edited = hprc.mapping.with_channel("LW", None)
    assert "LW" not in hprc.remap(edited).channels


@pytest.mark.parametrize("bad,match", [
    ({"channels": {"XX": {"sensor": "UL", "axis": "z"}}}, "unknown channel"),
    ({"channels": {"LO": {"sensor": "UL", "axis": "z", "sign": 2}}}, "sign must be 1 or -1"),
    ({"channels": {"LO": {"axis": "z"}}}, "sensor must be"),
    ({"channels": {"LO": {"sensor": "UL", "minus": {"axis": "z"}}}}, "minus must be"),
    ({"format": "something-else", "channels": {}}, "expected 'coartic-mapping'"),
    ("{not json", "not valid JSON"),
    ("nonexistent-builtin", "unknown mapping"),
])
def test_bad_mappings_are_reported(bad, match):
    with pytest.raises(ValueError, match=match):
        resolve_mapping(bad, "hprc")
    with pytest.raises(UserError, match="channel mapping"):
        load_recording(HPRC, mapping=bad)


def test_format_can_be_forced_and_must_exist(tmp_path):
    with pytest.raises(UserError, match="unknown format"):
        load_recording(HPRC, format="wav")
    rec = load_recording(MOCHA, format="mocha-ascii")
    assert rec.n_frames == 966


def test_est_data_beyond_the_announced_frames_is_reported(tmp_path):
    rows = np.loadtxt(MOCHA)
    path = write_est(tmp_path / "x.ema", rows, "binary")
    path.write_bytes(path.read_bytes() + bytes(88))
    rec = load_recording(path)
    assert rec.n_frames == 966
    assert any("88 bytes after the 966 frames" in w for w in rec.warnings)
