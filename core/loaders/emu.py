"""EMU bundles (``*_bndl.json``): base64 WAV, base64 SSFF tracks and the annotation, read
with the database config (``*_DBconfig.json`` beside the bundle or above it) that names the
tracks and the levels."""

from __future__ import annotations

import base64
import binascii
import io
import json
import math
import re
from pathlib import Path
from typing import Any

import numpy as np

from ..files import MAX_JSON_BYTES, excerpt
from ..jsonio import JsonValueError, parse_json
from ..recording import Segment
from ._common import RawRecording, check_rate, decode_text, fail, mono_float32, read_bytes

FORMAT = "emu"
DESCRIPTION = "EMU bundle (_bndl.json) with its _DBconfig.json"

_SSFF_MAGIC = b"SSFF -- (c) SHLRC"
_SSFF_END = b"-----------------"
_SSFF_TYPES = {"DOUBLE": "f8", "FLOAT": "f4", "LONG": "i4", "SHORT": "i2", "BYTE": "u1",
               "CHAR": "i1"}
_POS = re.compile(r"^(?P<sensor>[A-Za-z0-9]+)_pos(?P<axis>[xyz])$", re.IGNORECASE)
#: level names that hold phones / words, in order of preference (case-insensitive)
_PHONE_LEVELS = ("phonetic", "phone", "phones", "phoneme", "phonemes", "segment", "segments",
                 "mau", "mas")
_WORD_LEVELS = ("word", "words", "ort", "orthography", "text", "kan")


def sniff_json(text: str) -> bool:
    head = text[:100000]
    return '"ssffFiles"' in head or ('"annotation"' in head and '"mediaFile"' in head)


def parse_ssff(data: bytes, where: str) -> tuple[dict[str, Any], dict[str, np.ndarray]]:
    """An SSFF file: ``(header, {column: (N, count) array})``. ValueError if malformed."""
    if not data.startswith(_SSFF_MAGIC):
        raise ValueError(f"{where} is not an SSFF track (no 'SSFF -- (c) SHLRC' line)")
    end = data.find(_SSFF_END)
    if end < 0:
        raise ValueError(f"{where}: SSFF header has no closing dashed line")
    nl = data.find(b"\n", end)
    if nl < 0:
        raise ValueError(f"{where}: SSFF data missing after the header")
    header_text = data[:end].decode("ascii", errors="replace")
    body = data[nl + 1:]
    header: dict[str, Any] = {"columns": []}
    for line in header_text.splitlines()[1:]:
        parts = line.split()
        if not parts:
            continue
        key = parts[0]
        if key == "Column":
            if len(parts) < 4 or parts[2].upper() not in _SSFF_TYPES:
                raise ValueError(f"{where}: bad SSFF column line {excerpt(line.strip())}")
            try:
                count = int(parts[3])
            except ValueError:
                count = 0
            if not 1 <= count <= 4096:
                raise ValueError(f"{where}: SSFF column {excerpt(parts[1])} has a bad value "
                                 "count")
            header["columns"].append((parts[1], parts[2].upper(), count))
        elif key in ("Record_Freq", "Start_Time"):
            try:
                header[key] = float(parts[1])
            except (IndexError, ValueError):
                raise ValueError(f"{where}: SSFF {key} is not a number") from None
        elif key == "Machine":
            header[key] = parts[1]
    if "Record_Freq" not in header or not header["columns"]:
        raise ValueError(f"{where}: SSFF header lacks Record_Freq or columns")
    order = ">" if header.get("Machine", "IBM-PC").upper() in ("SPARC", "SUN", "MAC") else "<"
    dtype = np.dtype([(name, order + _SSFF_TYPES[t], (n,)) for name, t, n in header["columns"]])
    if len(body) % dtype.itemsize:
        raise ValueError(f"{where}: SSFF data is {len(body)} bytes, not a whole number of "
                         f"{dtype.itemsize}-byte records (truncated?)")
    rec = np.frombuffer(body, dtype=dtype)
    cols = {name: rec[name].astype(np.float64).reshape(rec.shape[0], -1)
            for name, _, _ in header["columns"]}
    return header, cols


def _b64(path: Path, s: Any, what: str) -> bytes:
    if not isinstance(s, str):
        raise fail(path, f"{what} has no base64 data")
    try:
        return base64.b64decode(s, validate=True)
    except (binascii.Error, ValueError):
        raise fail(path, f"{what}: data is not valid base64") from None


def find_dbconfig(path: Path) -> Path | None:
    """The bundle's own database config.

    In an EMU database (``NAME_emuDB/SESSION_ses/BUNDLE_bndl/BUNDLE_bndl.json``) it is
    ``NAME_emuDB/NAME_DBconfig.json``; a bundle outside that structure takes the one
    ``*_DBconfig.json`` of its own folder (or of the nearest of the two folders above it).
    Several candidates in one folder are refused (FormatError naming them) rather than one
    guessed.
    """
    for folder in list(path.parents)[:4]:
        if folder.name.endswith("_emuDB"):
            own = folder / (folder.name[: -len("_emuDB")] + "_DBconfig.json")
            return own if own.is_file() else None
    folder = path.parent
    for _ in range(3):
        found = sorted(p for p in folder.glob("*_DBconfig.json") if p.is_file())
        if len(found) == 1:
            return found[0]
        if len(found) > 1:
            names = ", ".join(p.name for p in found[:4])
            raise fail(path, f"several EMU database configs in {folder.name or folder} "
                       f"({names}): put the bundle in its database's folder")
        if folder.parent == folder:
            break
        folder = folder.parent
    return None


def _pick_level(levels: list[dict], prefs: tuple[str, ...], kinds: tuple[str, ...]
                ) -> dict | None:
    by_name = {str(lv.get("name", "")).lower(): lv for lv in levels}
    for p in prefs:
        lv = by_name.get(p)
        if lv is not None and str(lv.get("type", "")).upper() in kinds:
            return lv
    return None


def read(path: Path, **_: Any) -> RawRecording:
    text = decode_text(path, read_bytes(path), "EMU bundle")
    try:
        bundle = parse_json(text)
    except JsonValueError as exc:
        raise fail(path, f"EMU bundle refused: {exc}") from None
    except json.JSONDecodeError as exc:
        raise fail(path, f"EMU bundle is not valid JSON ({exc.msg}, line {exc.lineno}); "
                   "truncated?") from None
    if not isinstance(bundle, dict) or "ssffFiles" not in bundle or "annotation" not in bundle:
        raise fail(path, "not an EMU bundle (needs 'ssffFiles', 'mediaFile' and 'annotation')")
    cfg_path = find_dbconfig(path)
    if cfg_path is None:
        raise fail(path, "EMU bundle without its database config: put the database's "
                   "*_DBconfig.json in the same folder (or a folder above)")
    try:
        config = parse_json(decode_text(cfg_path, read_bytes(cfg_path, MAX_JSON_BYTES),
                                        "DBconfig"))
    except JsonValueError as exc:
        raise fail(cfg_path, f"database config refused: {exc}") from None
    except json.JSONDecodeError as exc:
        raise fail(cfg_path, f"database config is not valid JSON ({exc.msg})") from None
    if not isinstance(config, dict) or "levelDefinitions" not in config:
        raise fail(cfg_path, "not an EMU database config (no levelDefinitions)")
    warnings: list[str] = []

    # -- tracks -------------------------------------------------------------------------------
    files = bundle["ssffFiles"]
    if not isinstance(files, list):
        raise fail(path, "ssffFiles must be a list")
    by_ext: dict[str, tuple[dict, dict[str, np.ndarray]]] = {}
    for i, f in enumerate(files):
        ext = str(f.get("fileExtension", f"#{i + 1}")) if isinstance(f, dict) else f"#{i + 1}"
        raw = _b64(path, f.get("data") if isinstance(f, dict) else None, f"track {ext}")
        try:
            by_ext[ext] = parse_ssff(raw, f"track {ext}")
        except ValueError as exc:
            raise fail(path, str(exc)) from None
    defs = config.get("ssffTrackDefinitions") or []
    known_ext = {str(d.get("fileExtension")) for d in defs if isinstance(d, dict)}
    for d in defs:
        ext, col = str(d.get("fileExtension")), str(d.get("columnName"))
        if ext not in by_ext:
            warnings.append(f"the DBconfig's track {d.get('name')} ({ext}) is not in the bundle")
        elif col not in by_ext[ext][1]:
            warnings.append(f"the DBconfig's track {d.get('name')}: column {col} not in {ext}")
    sensors: dict[str, np.ndarray] = {}
    axes: dict[str, tuple[str, ...]] = {}
    rates: dict[str, float] = {}
    starts: dict[str, float] = {}
    for ext, (hdr, cols) in by_ext.items():
        found: dict[str, dict[str, np.ndarray]] = {}
        for col, arr in cols.items():
            m = _POS.match(col)
            if m and arr.shape[1] == 1:
                found.setdefault(m["sensor"].upper(), {})[m["axis"].lower()] = arr[:, 0]
        if not found and ext not in known_ext:
            warnings.append(f"track file {ext} is not described by the DBconfig; left out")
        for name, ax in found.items():
            order = tuple(a for a in ("x", "y", "z") if a in ax)
            sensors[name] = np.column_stack([ax[a] for a in order])
            axes[name] = order
            rates[name] = check_rate(path, hdr["Record_Freq"], f"track {ext}: Record_Freq")
            starts[name] = float(hdr.get("Start_Time", 0.0))
            if not math.isfinite(starts[name]):
                raise fail(path, f"track {ext}: Start_Time is not finite")
    if not sensors:
        raise fail(path, "the bundle has no sensor tracks (SSFF columns named like ul_posz)")
    if len(set(rates.values())) > 1:
        raise fail(path, "sensor tracks have different rates: "
                   + ", ".join(f"{n} {r:g} Hz" for n, r in rates.items()))
    lengths = {n: a.shape[0] for n, a in sensors.items()}
    if len(set(lengths.values())) > 1:
        raise fail(path, "sensor tracks have different lengths: "
                   + ", ".join(f"{n} {m}" for n, m in lengths.items()))
    rate = next(iter(rates.values()))
    t0 = next(iter(starts.values()))

    # -- audio -------------------------------------------------------------------------------
    audio = audio_rate = None
    media = bundle.get("mediaFile")
    if isinstance(media, dict) and media.get("data"):
        import soundfile  # here, not at the top: only a bundle with audio needs it

        try:
            a, sr = soundfile.read(io.BytesIO(_b64(path, media["data"], "mediaFile")),
                                   dtype="float32", always_2d=True)
            audio, audio_rate = mono_float32(a), float(sr)
        except (soundfile.LibsndfileError, RuntimeError, TypeError) as exc:
            warnings.append(f"the bundle's audio cannot be read ({exc}); no audio")

    # -- levels ------------------------------------------------------------------------------
    ann = bundle["annotation"]
    if not isinstance(ann, dict):
        raise fail(path, "annotation must be an object")
    try:
        sr = float(ann.get("sampleRate") or audio_rate or 0)
    except (TypeError, ValueError):
        sr = 0.0
    if not sr > 0:
        raise fail(path, "annotation has no sampleRate")
    levels = [lv for lv in ann.get("levels", []) if isinstance(lv, dict)]
    level_defs = [d for d in config.get("levelDefinitions", []) if isinstance(d, dict)]
    known_levels = {str(d.get("name")) for d in level_defs}
    for lv in levels:
        if str(lv.get("name")) not in known_levels:
            warnings.append(f"level {lv.get('name')} is not defined in the DBconfig")
    phone_lv = _pick_level(levels, _PHONE_LEVELS, ("SEGMENT",))
    if phone_lv is None:
        segs = [lv for lv in levels if str(lv.get("type", "")).upper() == "SEGMENT"]
        phone_lv = segs[0] if segs else None
    items_by_id: dict[Any, Segment] = {}

    def seg_of(item: dict, lv_name: str) -> Segment:
        labels = item.get("labels") or []
        value = ""
        for lab in labels:
            if lab.get("name") == lv_name:
                value = str(lab.get("value", ""))
                break
        else:
            if labels:
                value = str(labels[0].get("value", ""))
        try:
            s0, dur = float(item["sampleStart"]), float(item["sampleDur"])
        except (KeyError, TypeError, ValueError):
            raise fail(path, f"level {lv_name}: item {item.get('id')} has no sampleStart/"
                       "sampleDur") from None
        return Segment(value, s0 / sr, (s0 + dur) / sr)

    phones: list[Segment] | None = None
    if phone_lv is not None:
        name = str(phone_lv.get("name"))
        phones = []
        for item in phone_lv.get("items", []):
            s = seg_of(item, name)
            phones.append(s)
            items_by_id[item.get("id")] = s
    # time-bearing items of every segment level, for the word spans
    for lv in levels:
        if str(lv.get("type", "")).upper() == "SEGMENT" and lv is not phone_lv:
            for item in lv.get("items", []):
                items_by_id.setdefault(item.get("id"), seg_of(item, str(lv.get("name"))))
    words: list[Segment] | None = None
    word_lv = _pick_level(levels, _WORD_LEVELS, ("SEGMENT", "ITEM"))
    if word_lv is not None:
        wname = str(word_lv.get("name"))
        words = []
        children: dict[Any, list[Any]] = {}
        for link in ann.get("links", []) or []:
            children.setdefault(link.get("fromID"), []).append(link.get("toID"))
        for item in word_lv.get("items", []):
            if str(word_lv.get("type")).upper() == "SEGMENT":
                words.append(seg_of(item, wname))
                continue
            label = next((str(lab.get("value", "")) for lab in item.get("labels", [])
                          if lab.get("name") == wname), "")
            spans, todo, seen = [], list(children.get(item.get("id"), [])), set()
            while todo:  # follow links down to items with times
                cid = todo.pop()
                if cid in seen:
                    continue
                seen.add(cid)
                if cid in items_by_id:
                    spans.append(items_by_id[cid])
                todo.extend(children.get(cid, []))
            if spans:
                words.append(Segment(label, min(s.start for s in spans),
                                     max(s.end for s in spans)))
            else:
                warnings.append(f"word {label!r} is linked to no timed item; left out")
    own = cfg_path.parent == path.parent
    meta = {"dbconfig": cfg_path.name if own else str(cfg_path), "bundle": str(ann.get("name", ""))}
    if phone_lv is not None:
        meta["phone_level"] = str(phone_lv.get("name"))
    return RawRecording(sensors=sensors, axes=axes, rate=rate, t0=t0, source="emu",
                        phones=phones, words=words, audio=audio, audio_rate=audio_rate,
                        labels_path=path, meta=meta, warnings=warnings)
