"""Phone timings in: MBROLA ``.pho`` files, typed phone strings, TextGrids and ``.lab`` files.

Every reader returns the project's :class:`~core.recording.Segment` list (raw labels, seconds,
from 0 for ``.pho`` files and typed strings). The label map is applied later, by the model
(:meth:`core.preset.Preset.missing` names the symbols the preset cannot place).

``.pho`` (what Festival and eSpeak NG write for MBROLA voices)::

    ; a comment
    _   200
    b    80
    a   120   50 180   100 170     <- name, duration (ms), then (position %, f0 Hz) pairs

``_`` is silence (the rest class). Times accumulate from 0. A line ``#`` (MBROLA's "flush")
is skipped. Typed phone strings: ``"_:200 b:80 a:120"`` (name ``:`` duration in ms).
"""

from __future__ import annotations

import re
from collections.abc import Iterable, Sequence
from pathlib import Path

import numpy as np

from .errors import FormatError, UserError
from .files import write_atomic
from .loaders._common import check_segments, decode_text, read_bytes
from .loaders.labelfiles import read_labels
from .params import CHANNELS
from .recording import Recording, Segment

PHO_SUFFIXES = (".pho",)
_LINE = r"[ \t]*(?:\S+[ \t]+\S+[ \t]*)?"
#: a text whose every line is blank or "name duration"
_NAME_DURATION_LINES = re.compile(rf"(?:{_LINE}\r?\n)*{_LINE}")


def _segments(labels: Sequence[str], durations_ms: np.ndarray) -> list[Segment]:
    edges = np.concatenate([[0.0], np.cumsum(durations_ms)]) / 1000.0
    ends = edges[1:].tolist()
    return [Segment(lab, a, b) for lab, a, b in zip(labels, edges[:-1].tolist(), ends,
                                                     strict=True)]


def _numbers(tokens: list[str]) -> np.ndarray | None:
    """The tokens as floats in one conversion, or None if one of them is not a number."""
    try:
        return np.fromiter(map(float, tokens), dtype=float, count=len(tokens))
    except ValueError:
        return None


def parse_pho(text: str, path: str | Path = "<pho>") -> list[Segment]:
    """Segments of an MBROLA ``.pho`` text; FormatError naming ``path`` and the line."""
    if ";" not in text and "#" not in text and _NAME_DURATION_LINES.fullmatch(text):
        tokens = text.split()  # the common case, name and duration only: split all at once
        if tokens:
            durs = _numbers(tokens[1::2])
            if durs is not None and np.all(np.isfinite(durs)) and np.all(durs >= 0):
                return _segments(tokens[0::2], durs)
    rows = []  # (line number, fields)
    for n, ln in enumerate(text.splitlines(), start=1):
        body = ln.split(";", 1)[0].split()
        if body and body != ["#"]:
            rows.append((n, body))
    if not rows:
        raise FormatError("the .pho file has no phones", path)
    names = [f[0] for _, f in rows]
    durs_txt = [f[1] if len(f) > 1 else "" for _, f in rows]
    durs = _numbers(durs_txt)
    bad = None
    if durs is None or not np.all(np.isfinite(durs)) or np.any(durs < 0):
        for (n, f), d in zip(rows, durs_txt, strict=True):
            v = _numbers([d])
            if v is None or not (np.isfinite(v[0]) and v[0] >= 0):
                bad = (n, f, "expected 'name duration_ms [position_% f0_Hz]...'"
                       if len(f) < 2 else f"the duration {d!r} is not a number of ms >= 0")
                break
    if bad is None:
        counts = np.fromiter((len(f) for _, f in rows), dtype=np.int64, count=len(rows))
        odd = np.flatnonzero(counts % 2 == 1)
        if odd.size:
            n, f = rows[odd[0]]
            bad = (n, f, "pitch points come in pairs 'position_% f0_Hz'")
        else:
            pitch_txt = [t for _, f in rows for t in f[2:]]
            pitch = _numbers(pitch_txt)
            if pitch is None or not np.all(np.isfinite(pitch)) or (
                pitch.size and (np.any(pitch[0::2] < 0) or np.any(pitch[0::2] > 100)
                                or np.any(pitch[1::2] < 0))):
                bad = _first_bad_pitch(rows)
    if bad is not None:
        n, f, why = bad
        raise FormatError(f"line {n}: {why}, got {' '.join(f)!r}", path)
    return _segments(names, durs)


def _first_bad_pitch(rows: list[tuple[int, list[str]]]) -> tuple[int, list[str], str]:
    for n, f in rows:
        vals = _numbers(f[2:])
        if vals is None or not np.all(np.isfinite(vals)):
            return n, f, "the pitch points must be numbers"
        if np.any(vals[0::2] < 0) or np.any(vals[0::2] > 100):
            return n, f, "a pitch point's position must be 0-100 %"
        if np.any(vals[1::2] < 0):
            return n, f, "a pitch point's f0 must be >= 0 Hz"
    raise AssertionError("no bad pitch point found")  # pragma: no cover


def read_pho(path: str | Path) -> list[Segment]:
    """Segments of an MBROLA ``.pho`` file (seconds from 0)."""
    path = Path(path)
    if not path.is_file():
        raise FormatError("no such file", path)
    data = read_bytes(path)
    return parse_pho(decode_text(path, data, ".pho file"), path)


def parse_phone_string(text: str) -> list[Segment]:
    """Segments of a typed phone string ``"_:200 b:80 a:120"`` (durations in ms, from 0)."""
    tokens = text.split()
    if not tokens:
        raise UserError("the phone string is empty (expected '_:200 b:80 a:120 ...')")
    names, durs = [], []
    for i, tok in enumerate(tokens, start=1):
        name, sep, d = tok.rpartition(":")
        v = _numbers([d]) if sep and name else None
        if v is None or not (np.isfinite(v[0]) and v[0] >= 0):
            raise UserError(f"phone {i} {tok!r}: expected NAME:DURATION_MS (b:80)")
        names.append(name)
        durs.append(v[0])
    return _segments(names, np.asarray(durs))


def is_pho(path: Path, text: str) -> bool:
    """Whether a labels file is a ``.pho``: by its suffix, else by its first phone line
    (a name and then a number, where ``.lab`` lines start with a time)."""
    if path.suffix.lower() in PHO_SUFFIXES:
        return True
    head = text.lstrip()
    if head.startswith(("File type", "{")):
        return False
    lines = text.splitlines()
    stripped = [ln.strip() for ln in lines]
    if "#" in stripped:  # an xwaves .lab: a header, '#', then lines that start with a time
        after = [ln.split() for ln in lines[stripped.index("#") + 1:] if ln.strip()]
        if after and _numbers(after[0][:1]) is not None:
            return False
    for ln in lines:
        body = ln.split(";", 1)[0].split()
        if body and body != ["#"]:
            return (len(body) >= 2 and _numbers(body[:1]) is None
                    and _numbers(body[1:2]) is not None)
    return True  # nothing but comments: an empty .pho


def read_timings(path: str | Path, tier: str | None = None) -> list[Segment]:
    """The phone segments of a ``.pho`` file, a TextGrid, a ``.lab`` file (seconds or HTK
    units) or a labels JSON sidecar, chosen by content (``.pho`` also by its suffix), as
    the file has them."""
    return read_phones(path, tier, check=False)[0]


def read_phones(
    path: str | Path, tier: str | None = None, check: bool = True,
) -> tuple[list[Segment], list[str]]:
    """(phone segments in time order, warnings) of a file :func:`read_timings` reads, checked
    as a labels file is: overlaps and backward segments are errors, zero-length ones are
    dropped with a warning. ``tier``: the TextGrid's phone tier (default: chosen by name)."""
    path = Path(path)
    if path.is_file():
        data = read_bytes(path)
        if data.strip():
            text = decode_text(path, data, "labels file")
            if is_pho(path, text):  # contiguous from 0 by construction
                segs = parse_pho(text, path)
                return drop_empty(segs) if check else (segs, [])
    phones = read_labels(path, tier=tier).phones
    if not phones:
        raise FormatError("no phone segments", path)
    if not check:
        return phones, []
    start = min(s.start for s in phones)
    end = max(s.end for s in phones)
    phones, warnings = check_segments(path, phones, start, end, "phone")
    if not phones:
        raise FormatError("no phone segments", path)
    return phones, warnings


def phones_from_string(text: str) -> tuple[list[Segment], list[str]]:
    """(segments, warnings) of a typed phone string (see :func:`parse_phone_string`)."""
    return drop_empty(parse_phone_string(text))


def drop_empty(segments: Sequence[Segment]) -> tuple[list[Segment], list[str]]:
    """The segments without the zero-length ones, and a warning naming those (phone timings
    from a .pho file or a typed string are contiguous by construction: nothing else to check)."""
    dur = np.fromiter((s.end - s.start for s in segments), dtype=float, count=len(segments))
    empty = np.flatnonzero(dur <= 1e-6)
    if not empty.size:
        return list(segments), []
    shown = ", ".join(f"{segments[i].label!r} at {segments[i].start:.3f} s" for i in empty[:5])
    more = f" and {empty.size - 5} more" if empty.size > 5 else ""
    keep = [s for s, d in zip(segments, dur, strict=True) if d > 1e-6]
    return keep, [f"dropped {empty.size} empty (zero-length) phone(s): {shown}{more}"]


def scale_rate(segments: Iterable[Segment], factor: float) -> list[Segment]:
    """The segments spoken ``factor`` times as fast: every time divided by ``factor``
    (2 halves every duration; 0.5 doubles them)."""
    if not (np.isfinite(factor) and factor > 0):
        raise UserError(f"the rate scale must be a positive number, not {factor}")
    return [Segment(s.label, s.start / factor, s.end / factor) for s in segments]


def pho_text(segments: Sequence[Segment]) -> str:
    """Segments as ``.pho`` text: the edges rounded to the ms (so that the durations add up
    to the rounded times), an empty label as ``_``, a gap before a segment as a ``_`` of its
    length. Labels with spaces cannot be written (the format splits on spaces)."""
    lines = []
    t = 0
    for s in segments:
        a, b = round(s.start * 1000), round(s.end * 1000)
        if a > t:
            lines.append(f"_ {a - t}")
        label = s.label.strip() or "_"
        if len(label.split()) != 1:
            raise UserError(f"the label {s.label!r} has spaces; a .pho file cannot hold it")
        lines.append(f"{label} {b - max(a, t)}")
        t = max(b, t)
    return "\n".join(lines) + "\n"


def write_pho(path: str | Path, segments: Sequence[Segment]) -> None:
    """Write segments as a ``.pho`` file (see :func:`pho_text`), atomically."""
    write_atomic(path, pho_text(segments).encode("utf-8"))


#: ``Recording.format`` of a phone sequence shown without recorded data
PHONES_FORMAT = "phones"
#: frames per second of such a recording's (empty) time base: where its model curves are drawn
PHONES_RATE = 100.0


def phones_recording(
    phones: Sequence[Segment], name: str, channels: Iterable[str] = CHANNELS,
    rate: float = PHONES_RATE,
) -> Recording:
    """A recording of ``phones`` without data, for synthesis: every channel in ``channels``
    missing (NaN) on frames 1 / ``rate`` apart from 0 to the last phone's end, the rest
    values 0 (the model's curves are its displacements from rest)."""
    if not phones:
        raise UserError("no phone segments to synthesise")
    end = max(s.end for s in phones)
    n = int(np.floor(end * rate + 1e-9)) + 1
    chans = list(channels)
    return Recording(
        path=Path(name), format=PHONES_FORMAT, rate=rate,
        channels={c: np.full(n, np.nan) for c in chans},
        phones=list(phones), rest_override={c: 0.0 for c in chans}, source=PHONES_FORMAT,
        load_warnings=["synthesised from phones: no recorded data; rest values 0 mm (the "
                       "curves are the model's displacements from rest)"])
