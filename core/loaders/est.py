"""Edinburgh Speech Tools tracks (``EST_File Track``, ascii and binary), the format of the
original MOCHA-TIMIT ``.ema`` files, and the headerless ASCII conversion of those files.

An EST track header is ``key value`` lines up to ``EST_Header_End``: ``DataType ascii|binary``,
``ByteOrder 01`` (little-endian) or ``10`` (big), ``NumFrames``, ``NumChannels``,
``EqualSpace``, ``BreaksPresent``, ``Channel_N name``. Each frame is the time, the break flag
(if breaks are present: 0 = no data in this frame) and the channels; binary frames are
float32 throughout. MOCHA channel names (``ui_x``, ``ul_y``, ...) are in 1/100 mm.
"""

from __future__ import annotations

import re
from pathlib import Path
from typing import Any

import numpy as np

from ..files import excerpt
from ._common import RawRecording, decode_text, fail, rate_from_times, read_bytes

FORMAT_EST = "est"
FORMAT_MOCHA = "mocha-ascii"
DESCRIPTION_EST = "Edinburgh Speech Tools track (EST_File Track, ascii or binary)"
DESCRIPTION_MOCHA = "MOCHA-TIMIT .ema as ASCII (time, flag, 20 channels)"

#: MOCHA-TIMIT's EMA channels in the order of its EST files (``*`` = unused coil).
MOCHA_CHANNELS: tuple[str, ...] = (
    "ui_x", "li_x", "ul_x", "ll_x", "tt_x", "ui_y", "li_y", "ul_y", "ll_y", "tt_y",
    "tb_x", "td_x", "v_x", "*", "bn_x", "tb_y", "td_y", "v_y", "*", "bn_y",
)
_MOCHA_SET = {c for c in MOCHA_CHANNELS if c != "*"}
_AXIS_NAME = re.compile(r"^(?P<sensor>.+?)[_.](?P<axis>[xyz])$", re.IGNORECASE)
_UNUSED = {"*", "", "-", "unused"}
_HEADER_END = b"EST_Header_End"


def sniff(head: bytes) -> bool:
    return head.startswith(b"EST_File Track")


def sensors_from_channels(names: list[str], data: np.ndarray, scale: float
                          ) -> tuple[dict[str, np.ndarray], dict[str, tuple[str, ...]]]:
    """Group channels ``ul_x``, ``ul_y`` into sensor ``UL`` with axes ``("x", "y")``."""
    groups: dict[str, dict[str, int]] = {}
    for j, name in enumerate(names):
        if name.strip().lower() in _UNUSED:
            continue
        m = _AXIS_NAME.match(name.strip())
        sensor, axis = (m["sensor"].upper(), m["axis"].lower()) if m else (name.strip(), "v")
        groups.setdefault(sensor, {})[axis] = j
    sensors, axes = {}, {}
    for sensor, cols in groups.items():
        order = tuple(sorted(cols, key=lambda a: "xyzv".index(a) if a in "xyzv" else 9))
        sensors[sensor] = np.column_stack([data[:, cols[a]] for a in order]) * scale
        axes[sensor] = order
    return sensors, axes


def _unit_scale(names: list[str], header: dict[str, str]) -> tuple[float, str]:
    unit = header.get("Units", header.get("Unit", header.get("units", ""))).strip().lower()
    scales = {"mm": 1.0, "cm": 10.0, "m": 1000.0, "0.01mm": 0.01, "1/100mm": 0.01}
    if unit in scales:
        return scales[unit], f"values in {unit}"
    if sum(n in _MOCHA_SET for n in names) >= 4:
        return 0.01, "MOCHA channel set: values in 1/100 mm, converted to mm"
    return 1.0, "no unit in the header: values taken as mm"


def _finish(path: Path, fmt: str, t: np.ndarray, present: np.ndarray | None,
            data: np.ndarray, names: list[str], header: dict[str, str]) -> RawRecording:
    rate, t0 = rate_from_times(path, t, "frame times")
    data = data.astype(np.float64)
    warnings: list[str] = []
    if present is not None:
        gaps = present == 0
        if gaps.any():
            data[gaps] = np.nan
            warnings.append(f"{int(gaps.sum())} frames are breaks (no data); treated as missing")
    scale, unit_note = _unit_scale(names, header)
    sensors, axes = sensors_from_channels(names, data, scale)
    if not sensors:
        raise fail(path, "the track has no channels")
    meta = {"units": unit_note}
    source = "mocha" if sum(n in _MOCHA_SET for n in names) >= 4 else "generic"
    return RawRecording(sensors=sensors, axes=axes, rate=rate, t0=t0, source=source,
                        meta=meta, warnings=warnings)


def read_est(path: Path, **_: Any) -> RawRecording:
    data = read_bytes(path)
    end = data.find(_HEADER_END)
    if end < 0:
        raise fail(path, "EST track header has no EST_Header_End line (truncated?)")
    nl = data.find(b"\n", end)
    body = data[nl + 1:] if nl >= 0 else b""
    try:
        lines = data[:end].decode("ascii").splitlines()
    except UnicodeDecodeError:
        raise fail(path, "EST track header is not ASCII text") from None
    header: dict[str, str] = {}
    channels: dict[int, str] = {}
    for line in lines[1:]:
        parts = line.strip().split(None, 1)
        if not parts:
            continue
        key, value = parts[0], (parts[1].strip() if len(parts) > 1 else "")
        if key.startswith("Channel_"):
            try:
                channels[int(key[len("Channel_"):])] = value
            except ValueError:
                raise fail(path, f"bad EST header line {excerpt(line.strip())}") from None
        else:
            header[key] = value
    try:
        n_frames = int(header["NumFrames"])
        n_chan = int(header["NumChannels"])
    except KeyError as exc:
        raise fail(path, f"EST track header lacks {exc.args[0]}") from None
    except ValueError:
        raise fail(path, "EST track header: NumFrames/NumChannels are not integers") from None
    if n_frames < 0 or not 0 < n_chan <= 4096 or n_frames > len(body):
        raise fail(path, f"EST track header: {n_frames} frames of {n_chan} channels does not "
                   f"fit a file of {len(data)} bytes")
    if int(header.get("NumAuxChannels", "0") or 0):
        raise fail(path, "EST tracks with aux channels are not supported")
    names = [channels.get(j, f"ch{j}") for j in range(n_chan)]
    breaks = header.get("BreaksPresent", "").lower() not in ("", "false", "0")
    kind = header.get("DataType", "ascii").lower()
    per = n_chan + 1 + int(breaks)
    if kind == "binary":
        order = {"01": "<", "10": ">"}.get(header.get("ByteOrder", "01"))
        if order is None:
            raise fail(path, f"EST ByteOrder {excerpt(header.get('ByteOrder', ''))} is neither "
                       "01 nor 10")
        need = n_frames * per * 4
        if len(body) < need:
            raise fail(path, f"EST track is truncated: header says {n_frames} frames "
                       f"({need} bytes), the file holds {len(body)} bytes "
                       f"({len(body) // (per * 4)} whole frames)")
        arr = np.frombuffer(body[:need], dtype=order + "f4").reshape(n_frames, per)
        extra = len(body) - need
    elif kind == "ascii":
        try:
            text = body.decode("ascii")
        except UnicodeDecodeError:
            raise fail(path, "EST ascii track data is not ASCII text") from None
        rows = [ln.split() for ln in text.splitlines() if ln.strip()]
        if len(rows) < n_frames:
            raise fail(path, f"EST track is truncated: header says {n_frames} frames, "
                       f"the file has {len(rows)}")
        bad = next((i for i, r in enumerate(rows[:n_frames]) if len(r) != per), None)
        if bad is not None:
            raise fail(path, f"EST frame {bad + 1} has {len(rows[bad])} values, expected {per} "
                       f"(time{', break' if breaks else ''} and {n_chan} channels)")
        extra = len(rows) - n_frames
        try:
            arr = np.array(rows[:n_frames], dtype=np.float64)
        except ValueError:
            raise fail(path, "EST ascii track has non-numeric values") from None
    else:
        raise fail(path, f"EST DataType {kind!r} is neither ascii nor binary")
    present = arr[:, 1] if breaks else None
    rec = _finish(path, FORMAT_EST, arr[:, 0], present, arr[:, 1 + int(breaks):], names, header)
    if extra > 0:
        unit = "bytes" if kind == "binary" else "lines"
        rec.warnings.append(f"{extra} {unit} after the {n_frames} frames the header announces; "
                            "ignored")
    return rec


def looks_numeric(line: str) -> bool:
    parts = line.replace(",", " ").split()
    if not parts:
        return False
    try:
        [float(p) for p in parts]
    except ValueError:
        return False
    return True


def read_mocha_ascii(path: Path, **_: Any) -> RawRecording:
    text = decode_text(path, read_bytes(path), "MOCHA ASCII file")
    rows = [ln.split() for ln in text.splitlines() if ln.strip()]
    if not rows:
        raise fail(path, "empty file")
    width = len(rows[0])
    if width != 2 + len(MOCHA_CHANNELS):
        raise fail(path, f"a headerless numeric table of {width} columns: MOCHA ASCII .ema has "
                   f"{2 + len(MOCHA_CHANNELS)} (time, flag, 20 channels); other tables need a "
                   "header row naming the columns (CSV)")
    bad = next((i for i, r in enumerate(rows) if len(r) != width), None)
    if bad is not None:
        raise fail(path, f"line {bad + 1} has {len(rows[bad])} values, the first line {width} "
                   "(truncated or damaged)")
    try:
        arr = np.array(rows, dtype=np.float64)
    except ValueError:
        raise fail(path, "non-numeric values in a MOCHA ASCII file") from None
    return _finish(path, FORMAT_MOCHA, arr[:, 0], arr[:, 1], arr[:, 2:], list(MOCHA_CHANNELS),
                   {})
