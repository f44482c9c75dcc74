"""Presets: JSON round trip, defaults, validation messages, label map, speech rate."""

from __future__ import annotations

import json

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from core.errors import FormatError
from core.labels import LabelMap
from core.params import DEFAULTS, PARAM_NAMES
from core.preset import Preset


def test_missing_fields_take_the_spec_defaults(tmp_path):
    path = tmp_path / "p.json"
    path.write_text(json.dumps({
        "format": "coartic-preset", "version": 1, "model": {"variant": "printed"},
        "channels": {"LO": {"unit": "mm"}},
        "phonemes": {"B": {"LO": {"T": -12.5, "k_R": 1}}},
    }))
    p = Preset.load(path)
    assert p.variant == "printed"
    vals = p.params("B", "LO")
    assert vals["T"] == -12.5 and vals["k_R"] == 1.0
    for name in PARAM_NAMES:
        if name not in ("T", "k_R"):
            assert vals[name] == DEFAULTS[name]
    # a phoneme with no class member in the preset (a vowel here, a name outside the
    # inventory) gets the defaults too, and is reported; a consonant takes B's values
    assert p.params("UW", "LO") == DEFAULTS
    assert p.params("XQ", "LO") == DEFAULTS
    assert p.params("ZH", "LO") == vals
    assert p.missing(["B", "ZH1", "UW1", "XQ", "sil"]) == ["#", "UW", "XQ"]


@pytest.mark.parametrize(
    "text, words",
    [
        ("{not json", ["not valid JSON", "line 1"]),
        ('{"format": "something-else"}', ["format"]),
        ('{"version": 7}', ["version 7"]),
        ('{"model": {"variant": "sideways"}}', ["model.variant", "sideways"]),
        ('{"phonemes": {"B": {"LO": {"a": 2.0}}}}', ["phonemes.B.LO.a", "out of range"]),
        ('{"phonemes": {"B": {"LO": {"q_bw": -1}}}}', ["phonemes.B.LO.q_bw"]),
        ('{"phonemes": {"B": {"LO": {"T": "wide"}}}}', ["phonemes.B.LO.T", "number"]),
        ('{"phonemes": {"B": {"LO": {"tension": 1}}}}', ["unknown parameter", "tension"]),
        ('{"phonemes": {"B": {"LO": {"T": NaN}}}}', ["finite"]),
        ('{"phonemes": ["B"]}', ["phonemes must be an object"]),
        ('{"label_map": {"groups": {"P": 3}}}', ["label_map"]),
        ('[1, 2]', ["JSON object"]),
    ],
)
def test_malformed_presets_name_the_file_and_the_field(tmp_path, text, words):
    path = tmp_path / "bad.json"
    path.write_text(text)
    with pytest.raises(FormatError) as err:
        Preset.load(path)
    msg = str(err.value)
    assert str(path) in msg and "\n" not in msg
    for w in words:
        assert w in msg


def test_unreadable_and_missing_files(tmp_path):
    with pytest.raises(FormatError, match="no such file"):
        Preset.load(tmp_path / "nope.json")
    bad = tmp_path / "latin1.json"
    bad.write_bytes(b'{"provenance": {"by": "\xe9"}}')
    with pytest.raises(FormatError, match="not UTF-8 text .byte 0xe9"):
        Preset.load(bad)


def test_label_map_and_speech_rate_reach_the_segment_parameters():
    p = Preset(label_map=LabelMap(groups={"P": "BMP", "B": "BMP", "M": "BMP"}), rate_ref=12.0)
    p.set("BMP", "LO", "T", -15.0)
    p.set("BMP", "LO", "k_R", 1.0)
    p.set("UW", "LO", "T", 2.0)
    p.set("UW", "LO", "T_rate", -0.5)
    p.set("#", "LO", "T", 0.0)
    arr = p.segment_params(["sil", "B", "UW1", "M", "sp"], "LO", speech_rate=14.0)
    np.testing.assert_allclose(arr["T"], [0.0, -15.0, 2.0 - 0.5 * 2.0, -15.0, 0.0])
    np.testing.assert_allclose(arr["k_R"], [0, 1, 0, 1, 0])
    # without a rate the targets are as given
    assert p.segment_params(["UW2"], "LO")["T"][0] == 2.0


def test_set_refuses_out_of_range_values_and_keeps_the_old_one():
    p = Preset()
    p.set("AA", "JO", "a", 0.5)
    with pytest.raises(ValueError, match="out of range"):
        p.set("AA", "JO", "a", 1.5)
    assert p.get("AA", "JO", "a") == 0.5


_value = {
    "T": st.floats(-60, 60), "a": st.floats(0.001, 1), "q_bw": st.floats(0.01, 1e4),
    "q_fw": st.floats(0.01, 1e4), "c_bw": st.floats(0.3, 4), "c_fw": st.floats(0.3, 4),
    "k_R": st.floats(0, 1), "b_bw": st.floats(-1, 1), "b_fw": st.floats(-1, 1),
    "p_bw": st.floats(0.05, 8), "p_fw": st.floats(0.05, 8), "dt": st.floats(-0.1, 0.1),
    "T_rate": st.floats(-5, 5),
}
_entry = st.fixed_dictionaries({}, optional=_value)
_labels = st.text("ABCDEFGHIJKLMNOPQRSTUVWXYZ#@", min_size=1, max_size=3)
_presets = st.builds(
    Preset,
    phonemes=st.dictionaries(_labels, st.dictionaries(st.sampled_from(["LO", "ULP", "JO"]),
                                                      _entry, max_size=3), max_size=6),
    variant=st.sampled_from(["monotone", "printed"]),
    rate_ref=st.none() | st.floats(1, 30),
    label_map=st.builds(LabelMap, groups=st.dictionaries(_labels, _labels, max_size=3)),
    provenance=st.fixed_dictionaries({"note": st.text(max_size=20)}),
)


@settings(max_examples=60, deadline=None)
@given(_presets)
def test_any_preset_round_trips_through_a_file(tmp_path_factory, preset):
    path = tmp_path_factory.mktemp("rt") / "p.json"
    preset.save(path)
    back = Preset.load(path)
    assert back.to_json() == preset.to_json()
    assert back.phonemes == preset.phonemes
