"""Label files: Praat TextGrids (praatio), ``.lab`` files and the JSON sidecar.

``.lab``: one ``start end label`` line per segment in seconds (MOCHA), the same in HTK's
100 ns units (integers), or the xwaves/ESPS form (a header, a ``#`` line, then
``end_time colour label`` lines). JSON sidecar (``<recording stem>.labels.json``)::

    {"format": "coartic-labels", "version": 1, "source": "...",
     "phones": [{"label": "p", "start": 0.10, "end": 0.18}, ...],
     "words":  [{"label": "spala", "start": 6.455, "end": 7.382}]}

Either tier may be left out. A TextGrid's phone tier is the interval tier named phones,
phone, segments, ... (else the first interval tier that is not the word tier); its word
tier is named words, word, ort, ... Empty TextGrid intervals are kept (they are pauses).
"""

from __future__ import annotations

import json
import os
from dataclasses import dataclass
from pathlib import Path

from ..files import MAX_JSON_BYTES
from ..jsonio import JsonValueError, parse_json
from ..recording import Segment
from ._common import decode_text, fail, read_bytes

LABELS_FORMAT = "coartic-labels"
_PHONE_TIERS = ("phones", "phone", "phonemes", "phoneme", "segments", "segment", "mau",
                "phonetic", "phon")
_WORD_TIERS = ("words", "word", "ort", "orthography", "text")
#: sidecar names looked for beside a recording without labels of its own, in order
SIDECAR_SUFFIXES = (".labels.json", ".TextGrid", ".textgrid", ".lab")


@dataclass
class LabelSet:
    phones: list[Segment] | None = None
    words: list[Segment] | None = None


def find_sidecar(recording: Path) -> Path | None:
    stem = recording.name
    for suffix in (recording.suffix, ".json"):  # x_bndl.json, 0021.pos
        if suffix and stem.endswith(suffix):
            stem = stem[: -len(suffix)]
            break
    for suffix in SIDECAR_SUFFIXES:
        try:
            cand = recording.with_name(stem + suffix)
            if cand.is_file() and cand != recording:
                return cand
        except (OSError, ValueError):  # a name too long for the file system: no sidecar
            continue
    return None


def read_labels(path: str | Path, tier: str | None = None) -> LabelSet:
    """Read a label file of any supported kind (chosen by content).

    ``tier``: the TextGrid interval tier to take the phones from (default: chosen by name).
    """
    path = Path(path)
    if not os.path.exists(path):
        raise fail(path, "labels file not found")
    data = read_bytes(path, MAX_JSON_BYTES, "labels file")
    if not data.strip():
        raise fail(path, "the labels file is empty")
    text = decode_text(path, data, "labels file")
    head = text.lstrip()
    if head.startswith('File type = "ooTextFile"') or head.startswith("File type = ooTextFile"):
        return _textgrid(path, text, tier)
    if head.startswith("{"):
        return _json(path, text)
    return _lab(path, text)


def _segments_json(path: Path, items: object, what: str) -> list[Segment]:
    if not isinstance(items, list):
        raise fail(path, f"'{what}' must be a list of {{label, start, end}}")
    out = []
    for i, it in enumerate(items):
        try:
            if isinstance(it, dict):
                out.append(Segment(str(it["label"]), float(it["start"]), float(it["end"])))
            else:
                label, start, end = it
                out.append(Segment(str(label), float(start), float(end)))
        except (KeyError, TypeError, ValueError):
            raise fail(path, f"{what}[{i}] needs a label, a start and an end (s)") from None
    return out


def _json(path: Path, text: str) -> LabelSet:
    try:
        data = parse_json(text)
    except JsonValueError as exc:
        raise fail(path, f"labels file refused: {exc}") from None
    except json.JSONDecodeError as exc:
        raise fail(path, f"labels file is not valid JSON ({exc.msg}, line {exc.lineno})"
                   ) from None
    if not isinstance(data, dict) or data.get("format", LABELS_FORMAT) != LABELS_FORMAT:
        raise fail(path, f"not a labels file (expected \"format\": \"{LABELS_FORMAT}\")")
    if "phones" not in data and "words" not in data:
        raise fail(path, "labels file has neither 'phones' nor 'words'")
    return LabelSet(
        phones=_segments_json(path, data["phones"], "phones") if "phones" in data else None,
        words=_segments_json(path, data["words"], "words") if "words" in data else None,
    )


def _textgrid(path: Path, text: str, tier: str | None = None) -> LabelSet:
    from praatio import textgrid
    from praatio.utilities import errors as tg_errors

    try:
        tg = textgrid.openTextgrid(str(path), includeEmptyIntervals=True,
                                   duplicateNamesMode="rename", reportingMode="silence")
    except (tg_errors.PraatioException, ValueError, IndexError, KeyError, UnicodeError) as exc:
        msg = str(exc).splitlines()[0] if str(exc) else type(exc).__name__
        raise fail(path, f"cannot read the TextGrid ({msg})") from None
    tiers = [tg.getTier(n) for n in tg.tierNames]
    intervals = [t for t in tiers if t.tierType == textgrid.INTERVAL_TIER]
    if not intervals:
        raise fail(path, "the TextGrid has no interval tier")
    by_name = {t.name.strip().lower(): t for t in intervals}
    words = next((by_name[n] for n in _WORD_TIERS if n in by_name), None)
    phones = next((by_name[n] for n in _PHONE_TIERS if n in by_name), None)
    if tier is not None:
        phones = next((t for t in intervals if t.name == tier), None)
        if phones is None:
            names = ", ".join(repr(t.name) for t in intervals)
            raise fail(path, f"the TextGrid has no interval tier {tier!r} (it has {names})")
    elif phones is None:
        phones = next((t for t in intervals if t is not words), None)
    return LabelSet(
        phones=None if phones is None else [Segment(e.label, e.start, e.end)
                                            for e in phones.entries],
        words=None if words is None else [Segment(e.label, e.start, e.end)
                                          for e in words.entries],
    )


def _lab(path: Path, text: str) -> LabelSet:
    lines = text.splitlines()
    if any(ln.strip() == "#" for ln in lines):  # xwaves / ESPS
        body = lines[[ln.strip() for ln in lines].index("#") + 1:]
        out, prev = [], 0.0
        for n, ln in enumerate(body, start=len(lines) - len(body) + 1):
            parts = ln.split(None, 2)
            if not parts:
                continue
            try:
                end = float(parts[0])
            except ValueError:
                raise fail(path, f"line {n}: its first field is not a time") from None
            label = parts[2].strip() if len(parts) > 2 else ""
            out.append(Segment(label, prev, end))
            prev = end
        if not out:
            raise fail(path, "the .lab file has no segments after its '#' line")
        return LabelSet(phones=out)
    rows = []
    for n, ln in enumerate(lines, start=1):
        parts = ln.split(None, 2)
        if not parts:
            continue
        if len(parts) < 2:
            raise fail(path, f"line {n}: expected 'start end label', found one field")
        try:
            a, b = float(parts[0]), float(parts[1])
        except ValueError:
            raise fail(path, f"line {n}: expected 'start end label' with times, the start "
                       "or the end is not a number") from None
        rows.append((parts[0], parts[1], a, b, parts[2].strip() if len(parts) > 2 else ""))
    if not rows:
        raise fail(path, "the .lab file has no segments")
    htk = all(s.lstrip("-").isdigit() and e.lstrip("-").isdigit() for s, e, *_ in rows) and max(
        r[3] for r in rows) >= 1e4
    scale = 1e-7 if htk else 1.0
    return LabelSet(phones=[Segment(lab, a * scale, b * scale) for _, _, a, b, lab in rows])
