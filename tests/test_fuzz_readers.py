"""Fuzzing the JSON readers with mutations of the bundled sessions, preset, mapping and a
labels file: every outcome is a valid object or one clean line naming the file; a session
that reads also survives a save/load round trip unchanged. Seeded (derandomize) and bounded."""

from __future__ import annotations

import json
from pathlib import Path
from typing import Any

from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st

from core.errors import UserError
from core.jsonio import read_json_file
from core.loaders import read_labels
from core.mapping import BUILTIN_MAPPINGS, ChannelMapping
from core.preset import Preset
from core.session import Session
from tests.paths import DATA, SESSIONS

FUZZ = settings(max_examples=250, deadline=None, derandomize=True, database=None,
                suppress_health_check=[HealthCheck.function_scoped_fixture,
                                       HealthCheck.too_slow])

_SESSION = (SESSIONS / "hprc.json").read_bytes()
_PRESET = (SESSIONS / "demo_preset.json").read_bytes()
_LABELS = json.dumps(json.loads((DATA / "ag501" / "0021.labels.json").read_text())).encode()
_MAPPING = json.dumps(next(iter(BUILTIN_MAPPINGS.values())).to_json()).encode()

#: values a hostile or damaged file puts where another value belongs
_HOSTILE: list[Any] = [
    None, True, False, 0, -1, -1e300, 1e300, 1e-320, 2**63, -(2**63), 0.5, "", "x" * 300,
    "../../../../etc/passwd", "/dev/zero", "\u0000", "\udc80", [], [1, 2], [[[[[]]]]], {},
    {"a": {"b": [None]}}, "NaN", "Infinity", [None] * 50, "\U0001F600",
]


def _nodes(obj: Any, path: tuple = ()) -> list[tuple]:
    out = [path]
    if isinstance(obj, dict):
        for k, v in obj.items():
            out.extend(_nodes(v, (*path, k)))
    elif isinstance(obj, list):
        for i, v in enumerate(obj[:8]):
            out.extend(_nodes(v, (*path, i)))
    return out


def _replace(obj: Any, path: tuple, value: Any) -> Any:
    if not path:
        return value
    head, rest = path[0], path[1:]
    if isinstance(obj, dict):
        return {**obj, head: _replace(obj[head], rest, value)}
    copy = list(obj)
    copy[head] = _replace(copy[head], rest, value)
    return copy


def _drop(obj: Any, path: tuple) -> Any:
    head, rest = path[0], path[1:]
    if not rest:
        if isinstance(obj, dict):
            return {k: v for k, v in obj.items() if k != head}
        return obj[:head] + obj[head + 1:]
    if isinstance(obj, dict):
        return {**obj, head: _drop(obj[head], rest)}
    copy = list(obj)
    copy[head] = _drop(copy[head], rest)
    return copy


@st.composite
def mutated(draw, original: bytes) -> bytes:
    """A structural mutation (a value replaced, a key dropped) or a byte-level one
    (truncation, a flipped byte, inserted bytes, a raw literal) of real JSON bytes."""
    kind = draw(st.sampled_from(["replace", "replace", "drop", "truncate", "flip", "insert",
                                 "literal"]))
    if kind in ("replace", "drop"):
        data = json.loads(original)
        nodes = _nodes(data)
        path = draw(st.sampled_from(nodes[1:] if len(nodes) > 1 else nodes))
        if kind == "drop" and path:
            mutated_obj = _drop(data, path)
        else:
            value = draw(st.sampled_from(_HOSTILE) | st.integers() | st.floats() | st.text(
                max_size=20))
            mutated_obj = _replace(data, path, value)
        return json.dumps(mutated_obj, allow_nan=True).encode("utf-8", "surrogatepass")
    n = len(original)
    if kind == "truncate":
        return original[: draw(st.integers(0, n - 1))]
    if kind == "flip":
        at = draw(st.integers(0, n - 1))
        return original[:at] + bytes([original[at] ^ draw(st.integers(1, 255))]) + \
            original[at + 1:]
    at = draw(st.integers(0, n))
    if kind == "insert":
        return original[:at] + draw(st.binary(min_size=1, max_size=8)) + original[at:]
    lit = draw(st.sampled_from([b"NaN", b"-Infinity", b"1e400", b"9" * 500, b"[" * 5000,
                                b"\xe9", b"\xff\xfe", b"{}" * 3]))
    return original[:at] + lit + original[at:]


def _check(path: Path, read) -> Any:
    try:
        return read(path)
    except UserError as exc:
        msg = str(exc)
        assert msg.startswith(f"{path}: "), msg
        assert "\n" not in msg and len(msg) < 600, msg
        msg.encode("utf-8")  # printable under a strict UTF-8 locale
        return None


@FUZZ
@given(data=mutated(_SESSION))
def test_mutated_sessions_read_cleanly_and_round_trip(tmp_path_factory, data):
    folder = tmp_path_factory.mktemp("s")
    path = folder / "s.json"
    path.write_bytes(data)
    s = _check(path, Session.load)
    if s is not None:
        out = folder / "again.json"
        s.save(out)
        back = Session.load(out)
        assert back.to_json() == s.to_json()


@FUZZ
@given(data=mutated(_PRESET))
def test_mutated_presets_read_cleanly(tmp_path_factory, data):
    path = tmp_path_factory.mktemp("p") / "p.json"
    path.write_bytes(data)
    p = _check(path, Preset.load)
    if p is not None:
        p.save(path)
        assert Preset.load(path).to_json() == p.to_json()


@FUZZ
@given(data=mutated(_LABELS))
def test_mutated_label_files_read_cleanly(tmp_path_factory, data):
    path = tmp_path_factory.mktemp("l") / "x.labels.json"
    path.write_bytes(data)
    _check(path, read_labels)


@FUZZ
@given(data=mutated(_MAPPING))
def test_mutated_mappings_read_cleanly(tmp_path_factory, data):
    path = tmp_path_factory.mktemp("m") / "m.json"
    path.write_bytes(data)

    def read(p: Path) -> ChannelMapping:
        obj = read_json_file(p, "mapping")
        try:
            return ChannelMapping.from_json(obj)
        except ValueError as exc:
            raise UserError(f"not a valid mapping: {exc}", p) from None

    _check(path, read)


_REF_SESSION = json.loads(_SESSION)
_REF_SESSION["recordings"][0]["path"] = str(DATA / "hprc" / "F01_B01_S01_R01_N.mat")
_REF = json.dumps(_REF_SESSION["recordings"][0]).encode()


@settings(max_examples=40, deadline=None, derandomize=True, database=None,
          suppress_health_check=[HealthCheck.function_scoped_fixture, HealthCheck.too_slow])
@given(ref=mutated(_REF))
def test_mutated_recording_entries_load_or_give_one_line_per_recording(tmp_path_factory, ref):
    try:
        entry = json.loads(ref)
    except ValueError:
        return  # byte-level damage: the session reader's part (above)
    data = dict(_REF_SESSION, recordings=[entry])
    path = tmp_path_factory.mktemp("r") / "s.json"
    path.write_text(json.dumps(data))
    s = _check(path, Session.load)
    if s is None:
        return
    recs, problems = s.load_recordings()
    assert len(recs) + len(problems) == 1
    for p in problems:
        assert "\n" not in p and len(p) < 600 and "Error:" not in p, p
