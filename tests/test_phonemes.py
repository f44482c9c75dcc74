"""The phoneme inventory, the symbol tables, the class fallback of presets."""

from __future__ import annotations

import json
import math
import shutil

import pytest

from core.errors import FormatError
from core.labels import LabelMap
from core.loaders import load_recording
from core.params import DEFAULTS, PARAM_NAMES, PARAM_SPECS
from core.phonemes import (
    LEVELS,
    PHONEMES,
    SYMBOL_TABLES,
    class_chain,
    class_members,
    phoneme_class,
    tie_key,
    to_model,
)
from core.preset import Preset
from tests.paths import DATA, EMU, HPRC, MOCHA, SESSIONS

AG501 = DATA / "ag501" / "0021.pos"
LABELLED = [HPRC, EMU, MOCHA]


def _demo_json() -> dict:
    return json.loads((SESSIONS / "demo_preset.json").read_text())


@pytest.mark.parametrize("path", LABELLED, ids=lambda p: p.name)
def test_every_bundled_phone_label_resolves_to_a_model_phoneme(path, demo_preset):
    rec = load_recording(path)
    labels = [s.label for s in rec.phones]
    assert labels
    for lm in (LabelMap(), demo_preset.label_map):
        assert lm.unknown(labels) == []
        assert {lm(lab) for lab in labels} <= set(PHONEMES)
    assert not [w for w in rec.warnings if "name no model phoneme" in w]
    # and the demo preset has values for each of them, its own or a class's
    assert demo_preset.missing(labels) == []


def test_auto_says_when_it_reads_a_label_against_the_labels_own_alphabet(demo_preset):
    # MOCHA's .lab is MRPA, whose i is the lax vowel of "bit"; auto reads SAMPA's tense i
    assert LabelMap().misread([s.label for s in load_recording(MOCHA).phones]) == ("mrpa", ["i"])
    hint = [w for w in load_recording(MOCHA).warnings if "look like mrpa" in w]
    assert len(hint) == 1 and hint[0].startswith("fsew0_001.lab:") and "'i' as IY" in hint[0]
    # the demo preset groups i -> IH; an explicit alphabet is never second-guessed
    assert not [w for w in load_recording(MOCHA, label_map=demo_preset.label_map).warnings
                if "look like" in w]
    assert LabelMap(alphabet="sampa-de").misread(["S", "a:"]) == (None, [])
    # German SAMPA with S (the postalveolar fricative): auto would read ARPAbet's S
    assert LabelMap().misread(["S", "a:", "n", "&p:"]) == ("sampa-de", ["S"])
    assert LabelMap().misread([s.label for s in load_recording(HPRC).phones]) == ("arpabet", [])
    assert LabelMap().misread([s.label for s in load_recording(EMU).phones]) == ("sampa-de", [])


def test_the_ag501_sweep_has_words_only():
    rec = load_recording(AG501)
    assert rec.words and not rec.phones
    assert not [w for w in rec.warnings if "name no model phoneme" in w]


def test_every_symbol_of_every_table_names_an_inventory_phoneme():
    for alphabet, table in SYMBOL_TABLES.items():
        assert table, alphabet
        assert set(table.values()) <= set(PHONEMES), alphabet
    assert set(SYMBOL_TABLES) == {"arpabet", "sampa-en", "sampa-de", "sampa-it", "mrpa", "ipa"}


@pytest.mark.parametrize("alphabet", ["auto", "sampa-en", "sampa-de", "sampa-it"])
def test_sampa_m_d_u_map_to_the_demo_presets_M_D_UW(alphabet, demo_preset):
    lm = LabelMap(groups=dict(demo_preset.label_map.groups), alphabet=alphabet)
    got = [lm(x) for x in ("m", "d")] + ([lm("u:")] if alphabet != "sampa-it" else [lm("u")])
    assert got == ["M", "D", "UW"]
    for lab in ("m", "d", "u:"):  # under the demo preset's own map, its own entries
        assert demo_preset.resolve(lab).source == "entry"
    assert demo_preset.resolve("m").describe() == "m -> M (bilabial nasal)"


def test_italian_geminates_and_affricates_map_to_their_singletons():
    it = LabelMap(alphabet="sampa-it")
    assert [it(x) for x in ("tts", "ddz", "ttS", "ddZ", "kk", "pp", "JJ", "LL", "rr", "r")] == [
        "TS", "DZ", "CH", "JH", "K", "P", "NY", "LY", "RR", "RR"]
    assert [it(x) for x in ("ts", "dz", "tS", "dZ", "J", "L", "o", "O")] == [
        "TS", "DZ", "CH", "JH", "NY", "LY", "OW", "AO"]


def test_alphabets_disagree_where_the_symbols_do():
    # SAMPA S is the postalveolar fricative; ARPAbet S (and auto) the alveolar one
    assert LabelMap(alphabet="sampa-de")("S") == "SH"
    assert LabelMap()("S") == "S"
    # MOCHA's (MRPA) i is the lax vowel, SAMPA's the tense one
    assert LabelMap(alphabet="mrpa")("i") == "IH"
    assert LabelMap(alphabet="sampa-de")("i") == "IY"
    # lower-case ARPAbet only when asked for; IPA with stress and length marks
    assert LabelMap(alphabet="arpabet")("uh") == "UH"
    assert LabelMap(alphabet="ipa")("ˈuː") == "UW"
    assert to_model("t͡ʃ", "ipa") == "CH"
    assert LabelMap(alphabet="none")("m") == "m"
    assert LabelMap()("AH0") == "AH" and LabelMap()("sil") == "#"


def test_class_levels():
    assert [phoneme_class("M", lv) for lv in LEVELS] == [
        "M", "bilabial nasal", "bilabial", "labial consonant", "consonant"]
    assert class_chain("UW") == ("close back rounded vowel", "back rounded vowel",
                                 "rounded vowel", "vowel")
    assert phoneme_class("UW", 1) == phoneme_class("UW", "narrow")
    # a diphthong is classed by its first element
    assert phoneme_class("OW", "place") == "back rounded vowel"
    assert phoneme_class("#", "kind") == "rest"
    assert phoneme_class("BMP", 2) is None and class_chain("BMP") == ()
    assert set(class_members("bilabial")) == {"P", "B", "M"}
    for name in PHONEMES:
        chain = class_chain(name)
        assert len(chain) == len(LEVELS) - 1
        assert all(name in class_members(k) for k in chain)
    with pytest.raises(ValueError, match="level"):
        phoneme_class("M", "family")
    # tying: P and B share a key at the place level, M joins them there but not below
    assert tie_key("P", "place") == tie_key("B", "place") == tie_key("M", "place")
    assert tie_key("P", "narrow") == tie_key("B", "narrow") != tie_key("M", "narrow")
    assert tie_key("BMP", "place") == "BMP" and tie_key("M", 0) == "M"


def _hand_mean(phonemes: dict, members: list[str], channel: str, name: str) -> float:
    vals = [phonemes[m][channel].get(name, DEFAULTS[name]) for m in members]
    if PARAM_SPECS[name].log_scale:
        return math.prod(vals) ** (1.0 / len(vals))
    return sum(vals) / len(vals)


def test_an_unseen_M_takes_the_mean_of_the_bilabials_P_and_B():
    data = _demo_json()
    del data["phonemes"]["M"]
    # make B differ from P so that the mean (arithmetic for T, geometric for q) shows
    data["phonemes"]["B"]["LO"]["T"] = -4.0
    data["phonemes"]["B"]["LO"]["q_bw"] = 100.0
    preset = Preset.from_json(data)
    res = preset.resolve("m")
    assert res.source == "class" and res.class_key == "bilabial"
    assert set(res.members) == {"P", "B"}
    for ch in data["phonemes"]["P"]:
        got = preset.params("M", ch)
        for name in PARAM_NAMES:
            assert got[name] == pytest.approx(_hand_mean(data["phonemes"], ["P", "B"], ch, name))
    lo = preset.params("M", "LO")
    assert lo["q_bw"] == pytest.approx(math.sqrt(25.0 * 100.0))  # not the arithmetic 62.5
    assert lo["T"] == pytest.approx((data["phonemes"]["P"]["LO"]["T"] - 4.0) / 2)
    # the model gets the same values through segment_params
    seg = preset.segment_params(["sil", "m", "M", "B"], "LO")
    assert float(seg["T"][1]) == float(seg["T"][2]) == pytest.approx(lo["T"])
    assert preset.missing(["m", "B", "u:"]) == []


def test_the_nearest_class_wins_and_the_report_names_it():
    data = _demo_json()
    sh = data["phonemes"]["S"]  # any consonant's values serve for SH
    data["phonemes"]["SH"] = sh
    preset = Preset.from_json(data)
    assert preset.resolve("ZH").describe() == "ZH -> class postalveolar fricative (from SH)"
    assert preset.params("ZH", "LO") == preset.params("SH", "LO")
    # without SH the next level: the postalveolars the preset has (CH, R)
    del data["phonemes"]["SH"]
    preset = Preset.from_json(data)
    res = preset.resolve("ZH")
    assert (res.class_key, set(res.members)) == ("postalveolar", {"CH", "R"})


def test_an_unseen_u_takes_the_close_back_rounded_vowels():
    data = _demo_json()
    uw = data["phonemes"].pop("UW")
    data["phonemes"]["UH"] = uw
    data["phonemes"]["AO"] = data["phonemes"]["AA"]
    preset = Preset.from_json(data)
    res = preset.resolve("u:")
    assert (res.phoneme, res.class_key, res.members) == ("UW", "close back rounded vowel",
                                                         ("UH",))
    assert preset.params("UW", "ULP") == preset.params("UH", "ULP")
    # a name outside the inventory and the rest class without an entry take the defaults
    del data["phonemes"]["#"]
    preset = Preset.from_json(data)
    assert preset.missing(["u:", "sil", "XQ"]) == ["#", "XQ"]
    assert preset.params("XQ", "LO") == DEFAULTS


def test_setting_one_value_of_a_class_resolved_phoneme_keeps_the_others():
    data = _demo_json()
    del data["phonemes"]["M"]
    preset = Preset.from_json(data)
    before = preset.params("M", "LO")
    preset.set("M", "LO", "T", -11.0)
    after = preset.params("M", "LO")
    assert after["T"] == -11.0
    assert {k: v for k, v in after.items() if k != "T"} == {
        k: v for k, v in before.items() if k != "T"}


def test_an_unknown_label_is_reported_once_with_the_file(tmp_path):
    ema = tmp_path / MOCHA.name
    shutil.copy(MOCHA, ema)
    lines = MOCHA.with_suffix(".lab").read_text().splitlines()
    # rename two of the labelled phones to a symbol no table knows
    renamed, out = 0, []
    for line in lines:
        parts = line.split()
        if len(parts) == 3 and parts[2] in ("s", "z") and renamed < 2:
            parts[2] = "qq7"
            renamed += 1
        out.append(" ".join(parts))
    assert renamed == 2
    lab = tmp_path / "edited.lab"
    lab.write_text("\n".join(out) + "\n")
    rec = load_recording(ema, labels=lab)
    hits = [w for w in rec.warnings if "qq7" in w]
    assert len(hits) == 1 and hits[0].count("qq7") == 1
    assert hits[0].startswith("edited.lab:")
    # the same labels under an explicit group are known
    rec = load_recording(ema, labels=lab, label_map=LabelMap(groups={"qq7": "S"}))
    assert not [w for w in rec.warnings if "qq7" in w]


def test_old_preset_and_session_files_still_load():
    from core.session import Session

    preset = Preset.load(SESSIONS / "demo_preset.json")
    assert preset.label_map.alphabet == "auto"
    assert "alphabet" not in preset.to_json()["label_map"]  # the format is unchanged
    for path in sorted(SESSIONS.glob("*.json")):
        if path.name == "demo_preset.json":
            continue
        s = Session.load(path)
        assert s.label_map.alphabet == "auto"
        assert s.preset.phoneme_names() == preset.phoneme_names()


def test_the_alphabet_round_trips_and_a_bad_one_is_refused(tmp_path):
    lm = LabelMap(groups={"x": "X"}, alphabet="sampa-it")
    assert LabelMap.from_json(lm.to_json()) == lm
    data = _demo_json()
    data["label_map"]["alphabet"] = "klingon"
    path = tmp_path / "p.json"
    path.write_text(json.dumps(data))
    with pytest.raises(FormatError, match="alphabet.*klingon"):
        Preset.load(path)
