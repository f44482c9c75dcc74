"""The bundled real recordings load with the facts data/PROVENANCE.md states about them."""

from __future__ import annotations

import json

import numpy as np
import pytest

from core.labels import LabelMap
from core.loaders import load_recording
from core.mapping import BUILTIN_MAPPINGS, ChannelMapping
from core.recording import Recording, Segment, compute_rest
from tests.paths import DATA, EMU, HPRC, MOCHA

AG501 = DATA / "ag501" / "0021.pos"


@pytest.fixture(scope="module")
def hprc() -> Recording:
    return load_recording(HPRC)


@pytest.fixture(scope="module")
def emu() -> Recording:
    return load_recording(EMU)


@pytest.fixture(scope="module")
def mocha() -> Recording:
    return load_recording(MOCHA)


@pytest.fixture(scope="module")
def ag501() -> Recording:
    return load_recording(AG501)


def values_in(rec: Recording, channel: str, label: str, strip_stress: bool = True) -> list:
    """The channel's samples inside each phone with that label (stress digits dropped)."""
    lm = LabelMap()
    out = []
    for seg in rec.phones:
        if (lm(seg.label) if strip_stress else seg.label) == label:
            out.append(rec.channels[channel][rec.frames_in(seg)])
    return out


# -- HPRC (MVIEW) ------------------------------------------------------------------------------

def test_hprc_frames_rate_labels_audio(hprc):
    assert hprc.format == "mview" and hprc.source == "hprc"
    assert hprc.n_frames == 262 and hprc.rate == 100.0 and hprc.t0 == 0.0
    assert hprc.duration == pytest.approx(2.62)
    assert len(hprc.phones) == 29
    assert [p.label for p in hprc.phones[:5]] == ["sp", "DH", "AH0", "B", "ER1"]
    assert [w.label for w in hprc.words] == ["sp", "THE", "BIRCH", "CANOE", "SLID", "ON",
                                             "THE", "SMOOTH", "PLANKS", "sp"]
    assert hprc.audio_rate == 44100.0 and hprc.audio.shape == (114881,)
    assert hprc.audio.dtype == np.float32
    assert set(hprc.sensors) == {"TR", "TB", "TT", "UL", "LL", "ML", "JAW", "JAWL"}
    assert all(a.shape == (262, 3) for a in hprc.sensors.values())
    assert hprc.meta["sentence"] == "The birch canoe slid on the smooth planks."
    assert hprc.warnings == []


def test_hprc_gets_all_seven_channels(hprc):
    assert list(hprc.channels) == ["LO", "ULO", "LLO", "ULP", "LLP", "LW", "JO"]
    assert all(a.dtype == np.float64 and a.shape == (262,) for a in hprc.channels.values())
    assert hprc.units == {c: "mm" for c in hprc.channels}


def test_hprc_lip_distance_minimum_is_in_b(hprc):
    lo = hprc.channels["LO"]
    np.testing.assert_allclose(lo, hprc.sensors["UL"][:, 2] - hprc.sensors["LL"][:, 2])
    assert lo.min() == pytest.approx(17.5, abs=0.05)
    assert lo.max() == pytest.approx(35.7, abs=0.05)
    (b,) = values_in(hprc, "LO", "B")
    assert b.min() == pytest.approx(17.5, abs=0.05) and b.min() == lo.min()
    (m,) = values_in(hprc, "LO", "M")
    (p,) = values_in(hprc, "LO", "P")
    assert m.min() == pytest.approx(18.3, abs=0.05)
    assert p.min() == pytest.approx(19.4, abs=0.05)


def test_hprc_protrusion_and_width_in_uw_against_ih(hprc):
    uw = values_in(hprc, "ULP", "UW")
    (ih,) = values_in(hprc, "ULP", "IH")
    assert max(v.mean() for v in uw) == pytest.approx(11.5, abs=0.1)   # "smooth"
    assert ih.mean() == pytest.approx(6.8, abs=0.1)
    # ML_y (mouth-corner half-width) narrows in /uw/: LW = 2 ML_y is smaller there
    (lw_ih,) = values_in(hprc, "LW", "IH")
    assert all(v.mean() < lw_ih.mean() for v in values_in(hprc, "LW", "UW"))
    np.testing.assert_allclose(hprc.channels["LW"], 2 * hprc.sensors["ML"][:, 1])
    np.testing.assert_allclose(hprc.channels["JO"], -hprc.sensors["JAW"][:, 2])


def test_hprc_rest_is_the_median_over_the_pauses(hprc):
    t = hprc.times
    last = hprc.phones[-1]
    assert last.label == "sp" and last.end == pytest.approx(2.605, abs=1e-4)
    in_sp = (t < 0.2) | ((t >= last.start) & (t < last.end))  # frame 261 (2.61 s) is after
    assert in_sp.sum() == 40
    for c, a in hprc.channels.items():
        assert hprc.rest[c] == pytest.approx(np.median(a[in_sp]))
    assert hprc.rest == hprc.rest_default and hprc.rest_override == {}


def test_hprc_speech_rate_counts_non_rest_phones(hprc):
    speech = [p for p in hprc.phones if p.label != "sp"]
    assert len(speech) == 27
    assert hprc.speech_rate == pytest.approx(27 / (hprc.phones[-1].start - 0.2))


# -- EMU ---------------------------------------------------------------------------------------

def test_emu_frames_rate_and_zero_padding_is_missing(emu):
    assert emu.format == "emu" and emu.n_frames == 800 and emu.rate == 200.0
    assert emu.duration == pytest.approx(4.0)
    for c, a in emu.channels.items():
        assert np.isnan(a[760:]).all(), c        # the last 0.2 s are padding
        assert np.isfinite(a[:760]).all(), c
        assert emu.valid(c).sum() == 760
    assert any("padding" in w and "0.200 s" in w for w in emu.warnings)
    # the raw sensors carry the NaN too, so a remap keeps it
    assert np.isnan(emu.sensors["UL"][760:]).all()


def test_a_phone_that_takes_in_a_pause_is_reported_once(emu, hprc, mocha):
    # EMU's last /n/ runs 1.83 s to the end of the utterance, the lips at rest after the
    # first 0.2 s of it; the other sentences have no speech phone near that long
    (long,) = [w for w in emu.warnings if "longer than" in w]
    n = emu.phones[-2]
    assert n.label == "n" and n.duration > 1.8
    assert f"'n' {n.start:.3f}-{n.end:.3f} s" in long and "pause" in long
    assert not [w for r in (hprc, mocha) for w in r.warnings if "longer than" in w]


def test_emu_channels_lip_distance_and_bilabial(emu):
    assert list(emu.channels) == ["LO", "ULO", "LLO", "ULP", "LLP", "JO"]  # no corner sensor
    lo = emu.channels["LO"]
    assert np.nanmin(lo) == pytest.approx(16.35, abs=0.005)  # PROVENANCE.md rounds to 16.4
    assert np.nanmax(lo) == pytest.approx(31.5, abs=0.05)
    (b,) = values_in(emu, "LO", "b", strip_stress=False)
    assert b.min() == pytest.approx(np.nanmin(lo))
    # y is positive towards the back: the tongue back lies behind the tongue tip, the lips
    # in front of both; protrusion is -y
    y = {s: np.nanmean(emu.sensors[s][:, 1]) for s in ("UL", "TT", "TB")}
    assert y["UL"] < y["TT"] < y["TB"]
    np.testing.assert_allclose(emu.channels["ULP"], -emu.sensors["UL"][:, 1])


def test_emu_labels_audio_and_word_span(emu):
    assert len(emu.phones) == 32
    assert emu.phones[0] == Segment("&p:", 0.0, 0.35)
    b = next(p for p in emu.phones if p.label == "b")
    assert (b.start, b.end) == pytest.approx((0.64, 0.68))
    assert emu.audio_rate == 24000.0 and len(emu.audio) == 96001
    (word,) = emu.words  # an ITEM linked to the segments k ... @
    assert word.label == "Kneipe"
    assert (word.start, word.end) == pytest.approx((1.2, 1.53))
    assert emu.meta["dbconfig"] == "ema_DBconfig.json"
    # '&p:' is this database's pause: the rest value comes from the pauses
    assert emu.rest["LO"] == pytest.approx(np.median(emu.channels["LO"][:70]))


# -- MOCHA -------------------------------------------------------------------------------------

def test_mocha_frames_rate_audio_labels(mocha):
    assert mocha.format == "mocha-ascii" and mocha.source == "mocha"
    assert mocha.n_frames == 966 and mocha.rate == 500.0
    assert mocha.duration == pytest.approx(1.932)
    assert mocha.audio_rate == 16000.0
    assert len(mocha.audio) / mocha.audio_rate == pytest.approx(2.218, abs=1e-3)
    assert mocha.labels_path == MOCHA.with_suffix(".lab")
    assert [p.label for p in mocha.phones][:4] == ["sil", "breath", "sil", "dh"]
    # the .lab's last silence runs to 2.2 s, past the 1.932 s of EMA: clipped, with a warning
    assert mocha.phones[-1] == Segment("sil", 1.67, pytest.approx(1.932))
    assert any("'sil'" in w and "clipped" in w and "fsew0_001.lab" in w
               for w in mocha.warnings)


def test_mocha_units_axes_and_protrusion_sign(mocha):
    assert set(mocha.sensors) == {"UI", "LI", "UL", "LL", "TT", "TB", "TD", "V", "BN"}
    assert all(mocha.sensor_axes[s] == ("x", "y") for s in mocha.sensors)
    raw = np.loadtxt(MOCHA)
    np.testing.assert_allclose(mocha.sensors["UL"][:, 0], raw[:, 4] / 100)  # 1/100 mm -> mm
    # relative to the upper incisor; x is negative towards the front
    assert np.abs(mocha.sensors["UI"]).max() < 1.0
    assert mocha.sensors["UL"][:, 0].max() < 0 < mocha.sensors["TT"][:, 0].min()
    np.testing.assert_allclose(mocha.channels["ULP"], -mocha.sensors["UL"][:, 0])
    assert BUILTIN_MAPPINGS["mocha"].channels["ULP"].sign == -1
    # /w/ protrudes the lips (no bilabial in this sentence)
    (w,) = values_in(mocha, "ULP", "w", strip_stress=False)
    (dh,) = values_in(mocha, "ULP", "dh", strip_stress=False)
    assert w.mean() > dh.mean() + 1.0
    assert "LW" not in mocha.channels


# -- AG501 -------------------------------------------------------------------------------------

def test_ag501_frames_rate_words_from_sidecar(ag501):
    assert ag501.format == "ag50x" and ag501.source == "ag501"
    assert ag501.n_frames == 5021 and ag501.rate == 250.0
    assert ag501.duration == pytest.approx(20.08, abs=0.01)
    assert ag501.phones == []
    assert ag501.words == [Segment("spala", 6.455, 7.382), Segment("skavi", 15.328, 16.315)]
    assert ag501.labels_path == AG501.with_name("0021.labels.json")
    assert ag501.audio is None
    # no pauses are labelled: rest falls back to the whole recording, with a warning
    assert any(w.startswith("rest: no rest segments") for w in ag501.warnings)
    assert ag501.rest["LO"] == pytest.approx(np.median(ag501.channels["LO"]))


def test_ag501_sensor_layout(ag501):
    assert set(ag501.sensors) == {f"CH{i}" for i in range(1, 9)}
    assert ag501.meta["unused_sensors"].startswith("CH9, CH10")  # zero throughout
    for ref in ("CH1", "CH2"):                                 # reference sensors barely move
        assert np.ptp(ag501.sensors[ref], axis=0).max() < 0.5
    for moving in ("CH6", "CH7"):
        assert np.ptp(ag501.sensors[moving][:, 2]) > 4
    # channel 8 sits below the lower lip and moves with it (taken as the jaw)
    ll, ch8 = ag501.sensors["CH7"][:, 2], ag501.sensors["CH8"][:, 2]
    assert (ch8 < ll).all() and np.corrcoef(ll, ch8)[0, 1] > 0.95


def test_ag501_lip_distance_and_the_p_closure_in_spala(ag501):
    lo = ag501.channels["LO"]
    np.testing.assert_allclose(lo, ag501.sensors["CH6"][:, 2] - ag501.sensors["CH7"][:, 2])
    assert lo.min() == pytest.approx(7.3, abs=0.05)
    assert lo.max() == pytest.approx(20.9, abs=0.05)
    spala = lo[ag501.frames_in(ag501.words[0])]
    assert spala.min() == pytest.approx(7.4, abs=0.05)
    assert spala.min() < np.percentile(lo, 2)


# -- every bundled recording -------------------------------------------------------------------

@pytest.mark.parametrize("path", [HPRC, EMU, MOCHA, AG501], ids=lambda p: p.parent.name)
def test_bundled_recordings_share_one_type(path):
    rec = load_recording(path)
    assert isinstance(rec, Recording)
    assert {"LO", "ULO", "LLO", "ULP", "LLP", "JO"} <= set(rec.channels)
    assert rec.times.shape == (rec.n_frames,)
    assert rec.times[1] - rec.times[0] == pytest.approx(1 / rec.rate)
    assert set(rec.rest) == set(rec.channels) and all(np.isfinite(list(rec.rest.values())))
    assert len(rec.checksum()) == 64
    json.dumps(rec.summary())
    json.dumps(rec.mapping.to_json())
    for segs in (rec.phones, rec.words):
        for a, b in zip(segs, segs[1:], strict=False):
            assert a.start < a.end <= b.start + 1e-9
        for s in segs:
            assert rec.t0 - 1e-9 <= s.start and s.end <= rec.end + 1e-9


def test_licences_and_provenance_are_kept_with_the_data():
    assert (DATA / "PROVENANCE.md").is_file()
    assert (DATA / "mocha" / "LICENCE.txt").read_text().count("Queen Margaret") >= 1
    assert "MIT" in (DATA / "emu_ema" / "LICENSE").read_text()


# -- rest, remap ---------------------------------------------------------------------------------

def test_rest_override_and_remap(hprc):
    over = hprc.with_rest({"LO": 20.0, "XX": 3.0})
    assert over.rest["LO"] == 20.0 and over.rest_default["LO"] == hprc.rest["LO"]
    assert over.rest_override == {"LO": 20.0} and hprc.rest_override == {}
    assert over.with_rest({}).rest == hprc.rest
    only_lo = ChannelMapping.from_json(
        {"name": "lo-only", "channels": {"LO": {"sensor": "UL", "axis": "z",
                                                "minus": {"sensor": "LL", "axis": "z"}}}})
    r2 = over.remap(only_lo)
    assert list(r2.channels) == ["LO"] and r2.mapping.name == "lo-only"
    assert r2.rest["LO"] == 20.0  # the override of a remaining channel is kept
    np.testing.assert_array_equal(r2.channels["LO"], hprc.channels["LO"])
    # a mapping whose sensors this source lacks: no channel, a warning naming the sensor
    r3 = hprc.remap("emu")
    assert "JO" not in r3.channels
    assert any("JW" in w and "JO" in w for w in r3.warnings)
    assert hprc.remap("hprc").channels.keys() == hprc.channels.keys()


def test_compute_rest_ignores_nan_and_uses_the_label_map():
    t = np.arange(10) / 10
    a = np.array([np.nan, 1.0, 1.0, 5, 5, 5, 5, 5, 3.0, 3.0])
    phones = [Segment("pause", 0.0, 0.3), Segment("a", 0.3, 0.8), Segment("sil", 0.8, 1.0)]
    rest, warns = compute_rest({"LO": a}, t, phones, LabelMap(groups={"pause": "#"}))
    assert rest["LO"] == 2.0 and warns == []
    rest, warns = compute_rest({"LO": a}, t, phones[1:2])
    assert rest["LO"] == 5.0 and warns and "whole recording" in warns[0]
