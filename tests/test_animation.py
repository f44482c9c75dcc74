"""Phone timings in (.pho, typed strings) and talking-head formats out (CSV, MPEG-4 FAP, Live
Link Face), on the bundled recordings' labels and the demo preset."""

from __future__ import annotations

import csv
import json
import re

import numpy as np
import pytest

from cli.main import main
from core import animation
from core.errors import FormatError, UserError
from core.loaders import load_recording, read_labels
from core.preset import Preset
from core.recording import Segment, speech_rate
from core.synthesis import trajectory
from core.timings import parse_phone_string, read_pho, read_timings, write_pho
from tests.paths import DATA, DEMO_PRESET, EMU, HPRC

PRESET = DEMO_PRESET
MOCHA_LAB = DATA / "mocha" / "fsew0_001.lab"

#: ARKit's blendshapes in Apple's order (ARFaceAnchor.BlendShapeLocation), then Live Link
#: Face's rotations: typed here from the documentation, not taken from the code under test.
APPLE_ORDER = """
eyeBlinkLeft eyeLookDownLeft eyeLookInLeft eyeLookOutLeft eyeLookUpLeft eyeSquintLeft
eyeWideLeft eyeBlinkRight eyeLookDownRight eyeLookInRight eyeLookOutRight eyeLookUpRight
eyeSquintRight eyeWideRight jawForward jawRight jawLeft jawOpen mouthClose mouthFunnel
mouthPucker mouthRight mouthLeft mouthSmileLeft mouthSmileRight mouthFrownLeft mouthFrownRight
mouthDimpleLeft mouthDimpleRight mouthStretchLeft mouthStretchRight mouthRollLower
mouthRollUpper mouthShrugLower mouthShrugUpper mouthPressLeft mouthPressRight
mouthLowerDownLeft mouthLowerDownRight mouthUpperUpLeft mouthUpperUpRight browDownLeft
browDownRight browInnerUp browOuterUpLeft browOuterUpRight cheekPuff cheekSquintLeft
cheekSquintRight noseSneerLeft noseSneerRight tongueOut
""".split()
ROTATIONS = ("HeadYaw HeadPitch HeadRoll LeftEyeYaw LeftEyePitch LeftEyeRoll RightEyeYaw "
             "RightEyePitch RightEyeRoll").split()


def _bundled_phones():
    return {
        "hprc": load_recording(HPRC).phones,
        "emu": load_recording(EMU).phones,
        "mocha": read_labels(MOCHA_LAB).phones,
    }


@pytest.fixture(scope="module")
def bundled():
    return _bundled_phones()


@pytest.fixture(scope="module")
def mocha_pho(tmp_path_factory, bundled):
    path = tmp_path_factory.mktemp("pho") / "fsew0_001.pho"
    write_pho(path, bundled["mocha"])
    return path


def _read_csv(path):
    with open(path, newline="") as fh:
        rows = list(csv.reader(fh))
    return rows[0], np.array(rows[1:], dtype=float)


@pytest.mark.parametrize("source", ["hprc", "emu", "mocha"])
def test_bundled_labels_survive_a_pho_file_to_the_ms(tmp_path, bundled, source):
    phones = bundled[source]
    path = tmp_path / f"{source}.pho"
    write_pho(path, phones)
    back = read_timings(path)
    assert back[0].start == 0.0
    # every original segment comes back with its label and times (edges rounded to the ms);
    # a gap between segments (or before the first) comes back as a silence '_'
    by_start = {round(s.start * 1000): s for s in back}
    for s in phones:
        got = by_start[round(s.start * 1000)]
        assert got.label == (s.label.strip() or "_")
        assert got.start == pytest.approx(s.start, abs=5e-4 + 1e-9)
        assert got.end == pytest.approx(s.end, abs=5e-4 + 1e-9)
    extra = [s for s in back if round(s.start * 1000) not in
             {round(p.start * 1000) for p in phones}]
    assert all(s.label == "_" for s in extra)
    assert back[-1].end == pytest.approx(phones[-1].end, abs=5e-4)


def test_pho_comments_pitch_points_and_flush_lines():
    text = ("; made by hand\n_ 200\nb 80 0 120 100 118 ; pitch points\n#\n"
            "a 120 50 180\n\n_ 100\n")
    segs = read_timings_text(text)
    assert [(s.label, round(s.start, 3), round(s.end, 3)) for s in segs] == [
        ("_", 0.0, 0.2), ("b", 0.2, 0.28), ("a", 0.28, 0.4), ("_", 0.4, 0.5)]


def read_timings_text(text):
    from core.timings import parse_pho

    return parse_pho(text, "x.pho")


@pytest.mark.parametrize(
    "content, words",
    [
        ("_ 200\nb eighty\n", ["line 2", "duration"]),
        ("_ 200\n; fine\nb\n", ["line 3", "name duration_ms"]),
        ("_ 200\na 100 50\n", ["line 2", "pairs"]),
        ("_ 200\na 100 150 120\n", ["line 2", "0-100 %"]),
        ("a -5\n", ["line 1", "duration"]),
        ("_ 100\na 100 50 f0\n", ["line 2", "numbers"]),
        ("; nothing but a comment\n", ["no phones"]),
    ],
)
def test_bad_pho_lines_give_one_line_naming_file_and_line(tmp_path, capsys, content, words):
    pho = tmp_path / "bad.pho"
    pho.write_text(content)
    with pytest.raises(FormatError) as exc:
        read_pho(pho)
    assert str(pho) in str(exc.value)
    out = tmp_path / "out.csv"
    code = main(["synth", "--preset", str(PRESET), "--labels", str(pho), "--out", str(out)])
    err = capsys.readouterr().err.strip()
    assert code == 2 and not out.exists()
    assert len(err.splitlines()) == 1 and err.startswith(f"coartic synth: {pho}:")
    for w in words:
        assert w in err


def test_typed_phone_strings():
    segs = parse_phone_string("_:200 b:80  a:120")
    assert segs == [Segment("_", 0.0, 0.2), Segment("b", 0.2, 0.28), Segment("a", 0.28, 0.4)]
    for bad in ("b80", "b:x", ":80", "b:-3", "   "):
        with pytest.raises(UserError):
            parse_phone_string(bad)


def test_pho_and_lab_of_the_mocha_sentence_give_the_same_trajectories(tmp_path, mocha_pho):
    a, b = tmp_path / "lab.csv", tmp_path / "pho.csv"
    assert main(["synth", "--preset", str(PRESET), "--labels", str(MOCHA_LAB),
                 "--out", str(a)]) == 0
    assert main(["synth", "--preset", str(PRESET), "--labels", str(mocha_pho),
                 "--out", str(b)]) == 0
    (ha, da), (hb, db) = _read_csv(a), _read_csv(b)
    assert ha == hb == ["time_s"] + [f"{c}_mm" for c in Preset.load(PRESET).channel_names()]
    assert da.shape == db.shape and da.shape[0] > 100
    np.testing.assert_allclose(da, db, atol=1e-5)
    assert np.ptp(db[:, 1]) > 1.0  # the lips move


def _read_fap(path):
    lines = path.read_text().splitlines()
    head = lines[0].split()
    frames = []
    for k in range(int(head[3])):
        mask = [int(x) for x in lines[1 + 2 * k].split()]
        vals = [int(x) for x in lines[2 + 2 * k].split()]
        frames.append((mask, vals))
    assert len(lines) == 1 + 2 * int(head[3])
    return head, frames


def test_fap_file_reread_frame_by_frame_agrees_with_the_csv(tmp_path, mocha_pho):
    csv_path, fap_path = tmp_path / "m.csv", tmp_path / "m.fap"
    common = ["synth", "--preset", str(PRESET), "--labels", str(mocha_pho), "--fps", "25"]
    assert main([*common, "--out", str(csv_path)]) == 0
    assert main([*common, "--out", str(fap_path), "--format", "fap",
                 "--mns0", "32", "--mw0", "48"]) == 0
    header, table = _read_csv(csv_path)
    col = {h.removesuffix("_mm"): table[:, i] for i, h in enumerate(header)}
    head, frames = _read_fap(fap_path)
    assert head[0] == "2.1" and head[1] == "m" and float(head[2]) == 25
    assert int(head[3]) == len(frames) == table.shape[0]
    # the demo preset has all seven channels: LO is expressed through ULO and LLO
    faps = [3, 4, 5, 6, 7, 8, 9, 10, 11, 16, 17, 51, 52, 53, 54, 55, 56, 57, 58]
    want_mask = [1 if f in faps else 0 for f in range(1, 69)]
    mns, mw = 32 / 1024, 48 / 1024
    expect = {3: col["JO"] / mns, 4: -col["ULO"] / mns, 5: col["LLO"] / mns,
              6: 0.5 * col["LW"] / mw, 7: 0.5 * col["LW"] / mw, 16: col["LLP"] / mns,
              17: col["ULP"] / mns}
    for f in (8, 9, 51, 55, 56):
        expect[f] = expect[4]
    for f in (10, 11, 52, 57, 58):
        expect[f] = expect[5]
    for f in (53, 54):
        expect[f] = expect[6]
    got = np.empty((len(frames), len(faps)))
    for k, (mask, vals) in enumerate(frames):
        assert len(mask) == 68 and mask == want_mask
        assert vals[0] == k and len(vals) == 1 + sum(mask)
        got[k] = vals[1:]
    for i, f in enumerate(faps):
        # the CSV holds 6 decimals: a value on a rounding edge may differ by one unit
        assert np.abs(got[:, i] - np.rint(expect[f])).max() <= 1, f
        assert np.mean(got[:, i] == np.rint(expect[f])) > 0.99, f
    assert np.ptp(got[:, faps.index(3)]) > 10  # the jaw moves, in FAP units


def test_live_link_csv_reread_with_its_header_checked_name_by_name(tmp_path, mocha_pho):
    csv_path, ll_path = tmp_path / "m.csv", tmp_path / "m_ll.csv"
    common = ["synth", "--preset", str(PRESET), "--labels", str(mocha_pho), "--fps", "60"]
    assert main([*common, "--out", str(csv_path)]) == 0
    assert main([*common, "--out", str(ll_path), "--format", "livelink"]) == 0
    header, table = _read_csv(csv_path)
    col = {h.removesuffix("_mm"): table[:, i] for i, h in enumerate(header)}
    with open(ll_path, newline="") as fh:
        rows = list(csv.reader(fh))
    names = rows[0]
    assert names[:2] == ["Timecode", "BlendShapeCount"]
    want = [n[0].upper() + n[1:] for n in APPLE_ORDER] + ROTATIONS
    assert len(want) == 61
    for i, name in enumerate(want):
        assert names[2 + i] == name, (i, names[2 + i], name)
    assert len(names) == 63
    body = rows[1:]
    assert len(body) == table.shape[0]
    tc = re.compile(r"^(\d\d):(\d\d):(\d\d):(\d\d)\.(\d\d\d)$")
    for k, r in enumerate(body):
        assert r[1] == "61" and len(r) == 63
        h, m, s, f, sub = map(int, tc.match(r[0]).groups())
        assert (h * 3600 + m * 60 + s) * 60 + f == k and sub == 0
    w = np.array([r[2:] for r in body], dtype=float)
    assert w.min() >= 0 and w.max() <= 1
    preset = Preset.load(PRESET)
    jo_max = max(preset.get(p, "JO", "T") for p in preset.phonemes)
    jaw = w[:, want.index("JawOpen")]
    np.testing.assert_allclose(jaw, np.clip(col["JO"] / jo_max, 0, 1), atol=2e-6)
    assert jaw.max() > 0.2  # the jaw opens a fair part of the preset's widest
    driven = {d.target for d in animation.load_mapping("arkit").drives}
    for i, name in enumerate(want):
        if name not in driven:
            assert not w[:, i].any(), name


def test_a_mapping_override_names_the_channels_it_cannot_express(tmp_path, capsys, mocha_pho):
    shipped = json.loads(animation.FAP_MAPPING_FILE.read_text())
    del shipped["channels"]["LW"]
    mine = tmp_path / "no_width.json"
    mine.write_text(json.dumps(shipped))
    out = tmp_path / "m.fap"
    assert main(["synth", "--preset", str(PRESET), "--labels", str(mocha_pho), "--out", str(out),
                 "--format", "fap", "--mapping", str(mine)]) == 0
    err = capsys.readouterr().err
    assert "cannot express" in err and "LW" in err
    _, frames = _read_fap(out)
    assert all(frames[0][0][f - 1] == 0 for f in (6, 7, 53, 54))
    bad = tmp_path / "bad.json"
    bad.write_text('{"channels": {"LO": [{"fap": 99}]}}')
    assert main(["synth", "--preset", str(PRESET), "--labels", str(mocha_pho), "--out",
                 str(tmp_path / "x.fap"), "--format", "fap", "--mapping", str(bad)]) == 2
    assert str(bad) in capsys.readouterr().err


def test_rate_scale_compresses_the_timings_and_applies_t_rate(tmp_path, bundled):
    phones = bundled["mocha"]
    preset = Preset.load(PRESET)
    rate = speech_rate(phones, preset.label_map)
    preset.rate_ref = rate
    vowel = "IY"
    preset.set(vowel, "LO", "T_rate", 1.5)
    ppath = tmp_path / "rated.json"
    preset.save(ppath)
    out = tmp_path / "fast.csv"
    assert main(["synth", "--preset", str(ppath), "--labels", str(MOCHA_LAB), "--out", str(out),
                 "--rate-scale", "1.25", "--channels", "LO"]) == 0
    _, data = _read_csv(out)
    assert data[-1, 0] == pytest.approx(phones[-1].end / 1.25, abs=0.01)
    fast = [Segment(s.label, s.start / 1.25, s.end / 1.25) for s in phones]
    want = trajectory(preset, fast, data[:, 0], "LO", speech_rate=1.25 * rate)
    np.testing.assert_allclose(data[:, 1], want, atol=2e-6)
    plain = trajectory(preset, fast, data[:, 0], "LO", speech_rate=rate)
    assert np.abs(want - plain).max() > 0.5  # T_rate moved the /i/ targets


def test_typed_phones_on_the_command_line_and_unknown_symbols_once(tmp_path, capsys):
    out = tmp_path / "t.csv"
    phones = "_:200 b:80 xx:100 a:120 xx:90 _:200"
    assert main(["synth", "--preset", str(PRESET), "--phones", phones,
                 "--out", str(out), "--channels", "LO"]) == 0
    err = capsys.readouterr().err
    assert err.count("xx") == 1
    _, data = _read_csv(out)
    assert data[0, 0] == 0.0 and data[-1, 0] == pytest.approx(0.79)


def test_a_failed_export_leaves_the_previous_file_untouched(tmp_path, capsys, mocha_pho):
    out = tmp_path / "take1.fap"
    out.write_text("the previous export\n")
    bad = tmp_path / "bad.json"
    bad.write_text('{"channels": {"JO": [{"fap": "open_jaw"}]}}')
    assert main(["synth", "--preset", str(PRESET), "--labels", str(mocha_pho), "--out", str(out),
                 "--format", "fap", "--mapping", str(bad)]) == 2
    assert "channels.JO[0].fap" in capsys.readouterr().err
    assert out.read_text() == "the previous export\n"
    assert sorted(p.name for p in tmp_path.iterdir()) == ["bad.json", "take1.fap"]
    assert main(["synth", "--preset", str(PRESET), "--labels", str(mocha_pho), "--out", str(out),
                 "--format", "fap"]) == 0
    assert out.read_text().startswith("2.1 take1 100 ")
    assert sorted(p.name for p in tmp_path.iterdir()) == ["bad.json", "take1.fap"]


@pytest.mark.parametrize(
    "name, content",
    [
        ("speech.txt", "_ 250\nsil 250\na 250\n"),  # a .pho under another suffix
        ("xwaves.lab", "signal fsew0_001\nnfields 1\n#\n0.25 121 _\n0.5 121 sil\n"
                       "0.75 121 a\n"),
        ("htk.lab", "0 2500000 _\n2500000 5000000 sil\n5000000 7500000 a\n"),
        ("seconds.lab", "0 0.25 _\n0.25 0.5 sil\n0.5 0.75 a\n"),
    ],
)
def test_timings_files_are_told_apart_by_content(tmp_path, name, content):
    path = tmp_path / name
    path.write_text(content)
    segs = read_timings(path)
    assert [(s.label, round(s.start, 6), round(s.end, 6)) for s in segs] == [
        ("_", 0.0, 0.25), ("sil", 0.25, 0.5), ("a", 0.5, 0.75)]


def test_an_animation_takes_the_rate_it_is_given_else_the_phones_own():
    """The rate the user set for a recording reaches the animation (Export animation)."""
    preset = Preset.load(DEMO_PRESET)
    preset.rate_ref = 12.0
    for ph in preset.phoneme_names():
        preset.set(ph, "LO", "T_rate", 0.5)
    phones = load_recording(HPRC).phones
    own = speech_rate(phones, preset.label_map)
    a = animation.animate(preset, phones, 100.0, ["LO"])
    b = animation.animate(preset, phones, 100.0, ["LO"], speech_rate=own)
    c = animation.animate(preset, phones, 100.0, ["LO"], speech_rate=own + 10.0)
    np.testing.assert_array_equal(a.channels["LO"], b.channels["LO"])
    assert np.max(np.abs(c.channels["LO"] - a.channels["LO"])) > 1.0


def test_a_phone_sequence_keeps_its_warning_through_a_new_rate_or_rest():
    from core.recording import Segment
    from core.timings import phones_recording

    phones = [Segment("#", 0.0, 0.1), Segment("a", 0.1, 0.3), Segment("m", 0.3, 0.4),
              Segment("#", 0.4, 0.5)]
    rec = phones_recording(phones, "utterance.pho")
    for copy in (rec, rec.with_rate(11.0), rec.with_rest({**rec.rest_override, "LO": 2.0}),
                 rec.with_label_map(None)):
        assert len(copy.warnings) == 1 and copy.warnings[0].startswith("synthesised from phones")
    # the rest values are set (0 mm), so no word of a rest taken from a median
    assert not any(w.startswith("rest:") for w in rec.with_rate(11.0).warnings)
    # a rest the user did not set still says where it came from
    back = rec.with_rest({})
    assert any(w.startswith("rest: no valid samples") for w in back.warnings)
