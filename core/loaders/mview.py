"""MVIEW MATLAB structs (Haskins / Tiede's mview): a struct array of records NAME, SRATE,
SIGNAL; audio in one record; PHONES and WORDS (LABEL, OFFS = [start end] s) in the first."""

from __future__ import annotations

from pathlib import Path
from typing import Any

import numpy as np

from ..files import excerpt
from ..recording import Segment
from ._common import RawRecording, check_rate, fail, mono_float32, read_bytes

FORMAT = "mview"
DESCRIPTION = "MVIEW MATLAB struct (.mat)"

#: Column names of an MVIEW sensor SIGNAL by its number of columns (positions first).
_AXES = {1: ("v",), 2: ("x", "y"), 3: ("x", "y", "z")}
_MIN_AUDIO_RATE = 4000.0


def sniff(head: bytes) -> bool:
    return head.startswith(b"MATLAB 5.0 MAT-file") or head.startswith(b"MATLAB 7.3 MAT-file")


def _text(v: Any) -> str:
    if isinstance(v, str):
        return v
    a = np.asarray(v)
    if a.size == 0:
        return ""
    if a.dtype.kind in "US":
        return str(a.reshape(-1)[0])
    return str(v)


def _segments(path: Path, v: Any, what: str) -> list[Segment] | None:
    """PHONES / WORDS: records with LABEL and OFFS = [start end] in seconds."""
    if v is None:
        return None
    if isinstance(v, dict):
        v = [v]
    if isinstance(v, np.ndarray):
        if v.size == 0:
            return None
        v = list(v.reshape(-1))
    out = []
    for i, rec in enumerate(v):
        if not isinstance(rec, dict) or "LABEL" not in rec or "OFFS" not in rec:
            raise fail(path, f"{what} entry {i + 1} has no LABEL/OFFS")
        offs = np.asarray(rec["OFFS"], dtype=np.float64).reshape(-1)
        if offs.size != 2:
            raise fail(path, f"{what} entry {i + 1} ({_text(rec['LABEL'])!r}): OFFS must be "
                       f"[start end], has {offs.size} values")
        out.append(Segment(_text(rec["LABEL"]), float(offs[0]), float(offs[1])))
    return out


def _stored_shapes(path: Path, var: str) -> list[tuple[int, ...]]:
    """The SIGNAL shapes of the struct array ``var`` as stored (not squeezed)."""
    import scipy.io  # here, not at the top: reading a .mat file is the only use

    try:
        raw = scipy.io.loadmat(str(path), variable_names=[var], squeeze_me=False)[var]
        return [tuple(np.asarray(r["SIGNAL"]).shape) for r in raw.reshape(-1)]
    except Exception:  # noqa: BLE001 - then the squeezed shapes are all there is
        return []


def read(path: Path, **_: Any) -> RawRecording:
    head = read_bytes(path, head=128)  # the header only: scipy reads the file
    if head.startswith(b"MATLAB 7.3"):
        raise fail(path, "MATLAB v7.3 (HDF5) files are not supported; save it with "
                   "save(..., '-v7')")
    import scipy.io  # here, not at the top: commands that read no .mat file never load it

    try:
        mat = scipy.io.loadmat(str(path), simplify_cells=True)
    except Exception as exc:  # scipy raises many types for damaged files
        raise fail(path, f"cannot read the MAT file ({type(exc).__name__}: {exc})") from None
    records = None
    for name, value in mat.items():
        if name.startswith("__"):
            continue
        recs = [value] if isinstance(value, dict) else value
        if (isinstance(recs, list | np.ndarray) and len(recs) and all(
                isinstance(r, dict) and {"NAME", "SRATE", "SIGNAL"} <= set(r) for r in recs)):
            records = list(recs)
            var = name
            break
    if records is None:
        names = [n for n in mat if not n.startswith("__")]
        raise fail(path, "no MVIEW struct in this MAT file (a struct array with NAME, SRATE "
                   f"and SIGNAL); variables: {', '.join(names) or 'none'}")
    sensors: dict[str, np.ndarray] = {}
    axes: dict[str, tuple[str, ...]] = {}
    rates: dict[str, float] = {}
    audio = audio_rate = None
    warnings: list[str] = []
    raw_shapes: list[tuple[int, ...]] | None = None
    for i, r in enumerate(records):
        name = _text(r["NAME"]).strip() or f"S{i + 1}"
        try:
            rate = float(np.asarray(r["SRATE"], dtype=np.float64).reshape(-1)[0])
        except (TypeError, ValueError, IndexError):
            raise fail(path, f"record {name}: SRATE is not a number") from None
        rate = check_rate(path, rate, f"record {excerpt(name)}: SRATE")
        sig = np.asarray(r["SIGNAL"])
        if sig.dtype.kind not in "fiu":
            raise fail(path, f"record {name}: SIGNAL is not numeric")
        if name.upper() == "AUDIO" or (rate >= _MIN_AUDIO_RATE and (sig.ndim == 1 or
                                                                    sig.shape[1] <= 2)):
            if audio is None:
                audio, audio_rate = mono_float32(sig), rate
            continue
        if sig.ndim < 2:
            # simplify_cells squeezes both (N, 1) and (1, k) to 1-D: look at the stored shape
            if raw_shapes is None:
                raw_shapes = _stored_shapes(path, var)
            stored = raw_shapes[i] if i < len(raw_shapes) else sig.shape
            if len(stored) != 2 or stored[0] < 2:
                raise fail(path, f"record {excerpt(name)}: SIGNAL is "
                           f"{' x '.join(map(str, stored)) or 'a scalar'}; a sensor needs a "
                           "(frames x axes) matrix of at least 2 frames")
            sig = sig.reshape(stored)
        sig = sig.astype(np.float64).reshape(sig.shape[0], -1)
        if sig.shape[0] == 0:
            warnings.append(f"record {name} has no samples; left out")
            continue
        k = min(sig.shape[1], 3)
        sensors[name] = np.ascontiguousarray(sig[:, :k])
        axes[name] = _AXES[k]
        rates[name] = rate
    if not sensors:
        raise fail(path, f"the MVIEW struct {var!r} has no sensor records")
    rate_set = sorted(set(rates.values()))
    base = max(rates.values(), key=list(rates.values()).count)
    if len(rate_set) > 1:
        raise fail(path, "sensors have different sampling rates ("
                   + ", ".join(f"{n} {r:g} Hz" for n, r in rates.items() if r != base)
                   + f", others {base:g} Hz); resample them to one rate first")
    lengths = {n: a.shape[0] for n, a in sensors.items()}
    if len(set(lengths.values())) > 1:
        common = max(lengths.values(), key=list(lengths.values()).count)
        odd = ", ".join(f"{n} {m}" for n, m in lengths.items() if m != common)
        raise fail(path, f"sensors have different numbers of frames ({odd}; others {common})")
    phones = words = None
    meta: dict[str, str] = {"struct": var}
    for r in records:
        if phones is None:
            phones = _segments(path, r.get("PHONES"), "phone")
        if words is None:
            words = _segments(path, r.get("WORDS"), "word")
        for key in ("SENTENCE", "SOURCE"):
            if key.lower() not in meta and _text(r.get(key, "")).strip():
                meta[key.lower()] = _text(r[key]).strip()
    return RawRecording(sensors=sensors, axes=axes, rate=base, source="hprc",
                        phones=phones, words=words, audio=audio, audio_rate=audio_rate,
                        meta=meta, warnings=warnings)
