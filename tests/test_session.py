"""Sessions: exact JSON round trip, atomic saves, versions, moved and changed recordings."""

from __future__ import annotations

import json
import os
import shutil

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from core import session as session_mod
from core.errors import FormatError, UserError
from core.labels import LabelMap
from core.options import RefineOptions
from core.params import CHANNELS, PARAM_NAMES, PARAM_SPECS
from core.preset import Preset
from core.session import (
    ROLES,
    SCHEMA_VERSION,
    HistoryEntry,
    ParamBound,
    RecordingRef,
    Session,
    default_bound,
)
from tests.paths import HPRC, MOCHA, SESSIONS

# -- strategies ------------------------------------------------------------------------------

names = st.text(alphabet="ABCDEFGHIKLMNOPRSTUVWZ@:#", min_size=1, max_size=3)
channels = st.sampled_from(list(CHANNELS))
finite = st.floats(allow_nan=False, allow_infinity=False, min_value=-1e6, max_value=1e6)


def value_for(name: str):
    spec = PARAM_SPECS[name]
    lo, hi = spec.lower, spec.upper
    if name in ("T", "T_rate"):
        return st.floats(min_value=-100, max_value=100, allow_nan=False)
    if name == "dt":
        return st.floats(min_value=-10, max_value=10, allow_nan=False)
    return st.floats(min_value=lo, max_value=hi, allow_nan=False)


@st.composite
def presets(draw):
    p = Preset(label_map=LabelMap(groups=draw(st.dictionaries(names, names, max_size=3)),
                                  strip_stress=draw(st.booleans())),
               variant=draw(st.sampled_from(["monotone", "printed"])),
               rate_ref=draw(st.none() | st.floats(min_value=0.5, max_value=30)))
    for _ in range(draw(st.integers(0, 4))):
        ph, ch = draw(names), draw(channels)
        for n in draw(st.lists(st.sampled_from(list(PARAM_NAMES)), max_size=4, unique=True)):
            p.set(ph, ch, n, draw(value_for(n)))
    return p


@st.composite
def bounds(draw, name: str):
    """Valid bounds of one parameter: values it may take, a trust factor >= 1 for rates."""
    lo, hi = sorted((draw(value_for(name)), draw(value_for(name))))
    low_trust = 1.0 if PARAM_SPECS[name].log_scale else 1e-3
    trust = draw(st.none() | st.floats(min_value=low_trust, max_value=100))
    return ParamBound(lo, hi, draw(st.booleans()), trust)


@st.composite
def refs(draw):
    return RecordingRef(
        path=draw(st.sampled_from(["../data/a.mat", "rec/b.ema", "c d/e.json"])),
        sha256=draw(st.none() | st.text("0123456789abcdef", min_size=64, max_size=64)),
        format=draw(st.none() | st.sampled_from(["mview", "emu"])),
        mapping=draw(st.none() | st.just({"name": "hprc", "channels": {}})),
        rest_override=draw(st.dictionaries(channels, finite, max_size=2)),
        labels=draw(st.none() | st.just("x.TextGrid")),
        rate_override=draw(st.none() | st.floats(min_value=0.5, max_value=30)),
    )


@st.composite
def entries(draw):
    err = st.fixed_dictionaries({"rmse_mm": st.none() | finite, "mae_mm": st.none() | finite,
                                 "n": st.integers(0, 1000)})
    table = st.dictionaries(st.sampled_from(["a.mat", "b.ema"]), st.dictionaries(channels, err,
                                                                                  max_size=2),
                            max_size=2)
    return HistoryEntry(
        id=draw(st.text(min_size=1, max_size=4)), time="2026-01-01T00:00:00+00:00",
        channels=draw(st.lists(channels, max_size=3)),
        options={"reg_lambda": draw(finite), "backend": "jaxopt"},
        seed=draw(presets()).to_json(), proposal=draw(presets()).to_json(),
        before=draw(table), after=draw(table),
        accepted=draw(st.none() | st.booleans()),
        status=draw(st.sampled_from(["converged", "time", "cancelled"])),
        message=draw(st.text(max_size=20)), random_seed=draw(st.integers(0, 2**31)),
    )


@st.composite
def sessions(draw):
    s = Session(preset=draw(presets()))
    for ref in draw(st.lists(refs(), max_size=3)):
        s.add(ref)
    for ref in s.recordings:
        ref.role = draw(st.sampled_from(ROLES))
        ref.fit_span = draw(st.none() | st.just((0.5, 1.25)))
    for _ in range(draw(st.integers(0, 4))):
        key = (draw(names | st.just("*")), draw(channels | st.just("*")),
               draw(st.sampled_from(list(PARAM_NAMES))))
        s.bounds[key] = draw(bounds(key[2]))
    s.fit_channels = draw(st.lists(channels, min_size=1, max_size=3, unique=True))
    s.settings = RefineOptions.from_json({
        "channels": s.fit_channels, "reg_lambda": draw(finite.map(abs)),
        "n_starts": draw(st.integers(1, 8))})
    s.history = draw(st.lists(entries(), max_size=2))
    if draw(st.booleans()):
        s.extras = {"gui": {"zoom": draw(finite)}}
    return s


@settings(max_examples=60, deadline=None)
@given(sessions())
def test_any_session_round_trips_exactly(s):
    data = s.to_json()
    text = json.dumps(data)
    back = Session.from_json(json.loads(text))
    assert back == s
    assert back.to_json() == data


@settings(max_examples=15, deadline=None)
@given(sessions())
def test_round_trip_through_a_file(tmp_path_factory, s):
    path = tmp_path_factory.mktemp("s") / "session.json"
    s.save(path)
    back = Session.load(path)
    assert back.preset == s.preset and back.bounds == s.bounds and back.history == s.history


# -- atomic save --------------------------------------------------------------------------------

def test_a_crash_while_saving_leaves_the_old_file(tmp_path, monkeypatch):
    path = tmp_path / "s.json"
    s = Session.new()
    s.preset.set("B", "LO", "T", -8.0)
    s.save(path)
    before = path.read_bytes()
    s.preset.set("B", "LO", "T", -3.0)

    def boom(*a, **k):
        raise OSError("disk full")

    monkeypatch.setattr(os, "replace", boom)
    with pytest.raises(UserError, match="cannot write .disk full"):
        s.save(path)
    assert path.read_bytes() == before
    assert [p.name for p in tmp_path.iterdir()] == ["s.json"]  # no temporary left behind
    assert Session.load(path).preset.get("B", "LO", "T") == -8.0


# -- versions and bad files ---------------------------------------------------------------------

def test_a_newer_schema_is_refused_with_the_file_named(tmp_path):
    data = Session.new().to_json()
    data["schema_version"] = SCHEMA_VERSION + 1
    path = tmp_path / "new.json"
    path.write_text(json.dumps(data))
    with pytest.raises(FormatError) as exc:
        Session.load(path)
    msg = str(exc.value)
    assert "new.json" in msg and "newer" in msg and "\n" not in msg


@pytest.mark.parametrize("text,words", [
    ("{not json", "not valid JSON"),
    ('{"format": "coartic-preset"}', "format"),
    ('{"format": "coartic-session", "schema_version": 1, "bounds": {"a": 1}}', "bounds"),
    ('{"format": "coartic-session", "schema_version": 1, "preset": {"phonemes": '
     '{"B": {"LO": {"a": 2}}}}}', "out of range"),
    ('{"format": "coartic-session", "schema_version": 1, "fit_channels": ["XX"]}', "XX"),
])
def test_corrupt_files_give_a_clear_format_error(tmp_path, text, words):
    path = tmp_path / "bad.json"
    path.write_text(text)
    with pytest.raises(FormatError) as exc:
        Session.load(path)
    assert "bad.json" in str(exc.value) and words in str(exc.value)


def test_older_schema_versions_are_migrated(monkeypatch):
    """The migration chain runs from the file's version to the current one."""
    def v1_to_v2(data):
        data["fit_channels"] = data.pop("channels_to_fit")
        return data

    monkeypatch.setattr(session_mod, "SCHEMA_VERSION", 2)
    monkeypatch.setitem(session_mod.MIGRATIONS, 1, v1_to_v2)
    old = Session.new().to_json()
    old["schema_version"] = 1
    old["channels_to_fit"] = ["ULP"]
    del old["fit_channels"]
    s = Session.from_json(old)
    assert s.fit_channels == ["ULP"]
    assert "channels_to_fit" not in s.extras


# -- bounds ------------------------------------------------------------------------------------

def test_bound_lookup_falls_back_through_wildcards_to_the_defaults():
    s = Session.new()
    assert s.bound("AA", "LO", "T") == default_bound("AA", "LO", "T")
    assert s.bound("AA", "LO", "T").free and not s.bound("AA", "LO", "k_R").free
    assert not s.bound("#", "LO", "T").free  # the rest target is the rest value
    s.set_bound("*", "LO", "T", ParamBound(-25, 20, True))
    s.set_bound("B", "*", "T", ParamBound(-30, 0, True))
    assert s.bound("AA", "LO", "T") == ParamBound(-25, 20, True)
    assert s.bound("B", "LO", "T") == ParamBound(-30, 0, True)
    assert s.bound("AA", "JO", "T") == default_bound("AA", "JO", "T")
    s.set_bound("AA", "LO", "T", ParamBound(-25, 20, True))  # equals the wildcard: no entry
    assert ("AA", "LO", "T") not in s.bounds
    # the rest phoneme fixed on every channel, after the channels' ranges were set (as the
    # demo does): its entry must win over ("*", "LO", "T") although it equals its default
    s.set_bound("#", "*", "T", default_bound("#", "*", "T"))
    assert not s.bound("#", "LO", "T").free and not s.bound("#", "JO", "T").free
    assert not Session.from_json(s.to_json()).bound("#", "LO", "T").free
    # an entry for every phoneme is kept although it equals the default of most of them: the
    # rest target's default differs (fixed), and the entry says every phoneme
    s = Session.new()
    every = default_bound("AA", "LO", "T")
    s.set_bound("*", "LO", "T", every)
    assert s.bound("#", "LO", "T") == every and every.free


def test_the_demos_rest_target_bound_wins_over_the_channel_ranges():
    demo = Session.load(SESSIONS / "demo.json")
    for ch in ("LO", "LLO", "LW", "JO"):
        assert demo.bound("#", ch, "T") == ParamBound(-10, 10, True, None), ch
        assert demo.bound("AA", ch, "T") == demo.bound("*", ch, "T") != demo.bound("#", ch, "T")


# -- recordings --------------------------------------------------------------------------------

def test_demo_sessions_load_with_all_their_recordings():
    for name in ("demo.json", "hprc.json"):
        s = Session.load(SESSIONS / name)
        recs, problems = s.load_recordings()
        assert problems == [] and len(recs) == len(s.recordings) >= 1
    demo = Session.load(SESSIONS / "demo.json")
    assert {r.name for r in demo.recordings} >= {HPRC.name, MOCHA.name}
    assert all(not r.path.startswith("/") for r in demo.recordings)


def _copy_session(tmp_path):
    d = tmp_path / "work"
    d.mkdir()
    shutil.copy(HPRC, d / HPRC.name)
    shutil.copy(MOCHA, d / MOCHA.name)
    shutil.copy(MOCHA.with_suffix(".lab"), d / MOCHA.with_suffix(".lab").name)
    s = Session.new()
    s.path = d / "s.json"
    s.add_recording(d / HPRC.name)
    s.add_recording(d / MOCHA.name)
    s.save()
    return d, s


def test_moved_and_changed_recordings_give_messages_not_crashes(tmp_path):
    d, s = _copy_session(tmp_path)
    assert [r.path for r in s.recordings] == [HPRC.name, MOCHA.name]
    os.rename(d / HPRC.name, d / "elsewhere.mat")
    with open(d / MOCHA.name, "a") as fh:
        fh.write("\n")
    s = Session.load(d / "s.json")
    recs, problems = s.load_recordings()
    assert recs == [] and len(problems) == 2
    assert HPRC.name in problems[0] and "not found" in problems[0]
    assert MOCHA.name in problems[1] and "changed" in problems[1]
    recs, problems = s.load_recordings(accept_changed=True)
    assert len(recs) == 1 and len(problems) == 1


def test_saving_elsewhere_rewrites_relative_paths(tmp_path):
    d, s = _copy_session(tmp_path)
    other = tmp_path / "other" / "deeper"
    s.save(other / "s2.json")
    raw = json.loads((other / "s2.json").read_text())
    assert raw["recordings"][0]["path"] == f"../../work/{HPRC.name}"
    # outside the session's folder tree, and still found there
    recs, problems = Session.load(other / "s2.json").load_recordings()
    assert problems == [] and [r.path for r in recs] == [d / HPRC.name, d / MOCHA.name]


def test_rest_overrides_are_applied(tmp_path):
    d, s = _copy_session(tmp_path)
    s.recordings[0].rest_override = {"LO": 21.5}
    rec = s.load_recording(s.recordings[0])
    assert rec.rest["LO"] == 21.5


def test_a_user_speech_rate_overrides_the_labels_in_evaluation_and_survives_saving(tmp_path):
    """The rate set for the MOCHA sentence replaces the rate of its labels wherever the model
    takes it: under a preset with T_rate the trajectory moves, and the rate is saved."""
    from core import metrics

    d, s = _copy_session(tmp_path)
    preset = Preset.load(SESSIONS / "demo_preset.json")
    ref = s.recordings[1]
    rec = s.load_recording(ref)
    labels_rate = metrics.recording_rate(rec, preset)
    assert labels_rate is not None and rec.rate_override is None
    preset.rate_ref = labels_rate
    preset.set("IY", "LO", "T_rate", 1.5)  # "easy": /i/ twice
    plain = metrics.predicted_channel(preset, rec, "LO")

    ref.rate_override = 1.5 * labels_rate
    s.save()
    data = json.loads((d / "s.json").read_text())
    assert data["recordings"][1]["rate_override"] == pytest.approx(1.5 * labels_rate)
    assert "rate_override" not in data["recordings"][0]  # unset: not written
    again = Session.load(d / "s.json")
    assert again.recordings[1].rate_override == pytest.approx(1.5 * labels_rate)
    fast = again.load_recording(again.recordings[1])
    assert metrics.recording_rate(fast, preset) == pytest.approx(1.5 * labels_rate)
    assert fast.labels_rate == pytest.approx(rec.labels_rate)
    moved = metrics.predicted_channel(preset, fast, "LO")
    # the /i/ targets moved by T_rate x (rate - rate_ref) = 1.5 x 0.5 x the labels' rate
    shift = 1.5 * 0.5 * labels_rate
    assert np.nanmax(np.abs(moved - plain)) > 0.3 * shift
    assert np.nanmax(np.abs(moved - plain)) <= shift + 1e-9
    # without T_rate the rate changes nothing
    preset.set("IY", "LO", "T_rate", 0.0)
    np.testing.assert_array_equal(metrics.predicted_channel(preset, fast, "LO"),
                                  metrics.predicted_channel(preset, rec, "LO"))


@pytest.mark.parametrize("value", [0, -3, "fast", True, 1e6])
def test_a_bad_user_speech_rate_names_the_field(tmp_path, value):
    d, s = _copy_session(tmp_path)
    data = json.loads((d / "s.json").read_text())
    data["recordings"][0]["rate_override"] = value
    (d / "s.json").write_text(json.dumps(data))
    with pytest.raises(FormatError, match=r"recordings\[0\]\.rate_override"):
        Session.load(d / "s.json")
