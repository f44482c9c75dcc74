"""C3D motion-capture files (read with ezc3d): each 3D marker is a sensor (x, y, z).

ezc3d can hang or crash on a damaged file, so the header, the parameter section's chain of
entries and the data size are checked against the file first (C3D's 512-byte blocks: header
block, parameter blocks, data blocks)."""

from __future__ import annotations

import struct
from pathlib import Path
from typing import Any

import numpy as np

from ._common import RawRecording, check_rate, fail, read_bytes

FORMAT = "c3d"
DESCRIPTION = "C3D motion capture (markers as sensors)"
_BLOCK = 512
_UNIT_SCALE = {"mm": 1.0, "cm": 10.0, "m": 1000.0}
_NOT_MARKERS = ("ANGLES", "FORCES", "MOMENTS", "POWERS", "SCALARS", "REACTIONS")


def sniff(head: bytes) -> bool:
    return len(head) >= 2 and head[1] == 0x50 and head[0] >= 2


def check_structure(path: Path, data: bytes) -> None:
    """Reject what would make ezc3d misbehave: truncation anywhere, a broken entry chain."""
    if len(data) < _BLOCK or data[1] != 0x50:
        raise fail(path, "not a C3D file (no 512-byte header with the 0x50 key)")
    pstart = (data[0] - 1) * _BLOCK
    if pstart < _BLOCK or pstart + 4 > len(data):
        raise fail(path, "C3D file is truncated before its parameter section")
    nblocks, proc = data[pstart + 2], data[pstart + 3]
    if proc not in (84, 85, 86):
        raise fail(path, f"C3D parameter section has an unknown processor type {proc}")
    big = proc == 86
    i16 = ">h" if big else "<h"
    u16 = ">H" if big else "<H"
    pend = pstart + nblocks * _BLOCK
    if nblocks == 0 or pend > len(data):
        raise fail(path, f"C3D file is truncated inside its parameter section ({nblocks} "
                   f"blocks from byte {pstart}, the file has {len(data)} bytes)")
    pos = pstart + 4
    f32 = ">f" if big else "<f"
    groups: dict[int, str] = {}
    values: dict[tuple[int, str], float] = {}
    for _ in range(nblocks * _BLOCK):
        nchar = struct.unpack_from("b", data, pos)[0]
        if nchar == 0:
            break
        gid = struct.unpack_from("b", data, pos + 1)[0]
        name = data[pos + 2: pos + 2 + abs(nchar)].decode("ascii", "replace").upper()
        off_at = pos + 2 + abs(nchar)
        if off_at + 2 > pend:
            raise fail(path, "C3D parameter section is damaged (an entry runs past its end)")
        offset = struct.unpack_from(i16, data, off_at)[0]
        nxt = off_at + offset
        if offset != 0 and (offset < 0 or nxt <= pos or nxt + 2 > pend):
            raise fail(path, "C3D parameter section is damaged (bad link between entries)")
        limit = nxt if offset else pend
        if gid < 0:
            groups[-gid] = name
        elif gid > 0:  # a parameter: type, dimensions, data, description must fit the entry
            if off_at + 4 > limit:
                raise fail(path, f"C3D parameter {name} is damaged (cut short)")
            kind, ndims = struct.unpack_from("bB", data, off_at + 2)
            if kind not in (-1, 1, 2, 4):
                raise fail(path, f"C3D parameter {name} has an unknown type {kind}")
            dims = data[off_at + 4: off_at + 4 + ndims]
            size = abs(kind)
            for d in dims:
                size *= d
            at = off_at + 4 + ndims
            if len(dims) != ndims or at + size + 1 > limit:
                raise fail(path, f"C3D parameter {name} is damaged (its dimensions "
                           f"{'x'.join(map(str, dims))} do not fit its entry)")
            if ndims == 0 and kind == 2:
                values[(gid, name)] = float(struct.unpack_from(i16, data, at)[0])
            elif ndims == 0 and kind == 4:
                v = struct.unpack_from(f32, data, at)[0]
                values[(gid, name)] = v / 4.0 if proc == 85 else v
        if offset == 0:
            break
        pos = nxt
    else:
        raise fail(path, "C3D parameter section is damaged (no end of the entry list)")
    by_name = {(groups.get(g, ""), n): v for (g, n), v in values.items()}
    bytes_data = len(data) - max(pend, 0)
    p_used = by_name.get(("POINT", "USED"), 0.0)
    p_frames = by_name.get(("POINT", "FRAMES"), 0.0)
    a_used = by_name.get(("ANALOG", "USED"), 0.0)
    for key, v in (("POINT:USED", p_used), ("POINT:FRAMES", p_frames), ("ANALOG:USED", a_used)):
        if not (v == v and 0 <= v < 2**31):  # NaN or absurd
            raise fail(path, f"C3D parameter {key} is damaged ({v:g})")
    if p_used * max(p_frames, 1) * 8 > bytes_data * 2 + _BLOCK * 16:
        raise fail(path, f"C3D parameters announce {int(p_frames)} frames of {int(p_used)} "
                   f"points, more than the file's {len(data)} bytes can hold (damaged)")
    n_points, n_analog = struct.unpack_from(u16, data, 2)[0], struct.unpack_from(u16, data, 4)[0]
    first, last = struct.unpack_from(u16, data, 6)[0], struct.unpack_from(u16, data, 8)[0]
    dstart = (struct.unpack_from(u16, data, 16)[0] - 1) * _BLOCK
    if proc == 85:  # DEC floats: the sign bit is the top bit of the first 16-bit word
        is_float = bool(data[13] & 0x80)
    else:
        is_float = bool(data[12 if big else 15] & 0x80)
    n_frames = last - first + 1 if last >= first else 0
    need = dstart + n_frames * (4 * n_points + n_analog) * (4 if is_float else 2)
    if dstart < pend:
        raise fail(path, "C3D header puts the data inside the parameter section")
    if len(data) < need:
        raise fail(path, f"C3D file is truncated: {n_frames} frames need {need} bytes, the "
                   f"file has {len(data)}")


def read(path: Path, **_: Any) -> RawRecording:
    check_structure(path, read_bytes(path))
    import ezc3d

    try:
        c = ezc3d.c3d(str(path))
    except Exception as exc:  # ezc3d raises OSError, RuntimeError, ValueError
        raise fail(path, f"cannot read the C3D file ({exc})") from None
    params = c["parameters"]["POINT"]
    labels = [str(s).strip() for s in params["LABELS"]["value"]]
    pts = np.asarray(c["data"]["points"], dtype=np.float64)  # (4, markers, frames)
    if pts.ndim != 3 or pts.shape[1] == 0 or pts.shape[2] == 0:
        raise fail(path, "the C3D file has no 3D points")
    try:
        rate = float(np.asarray(params["RATE"]["value"]).reshape(-1)[0])
    except (KeyError, IndexError, ValueError):
        rate = float(c["header"]["points"]["frame_rate"])
    rate = check_rate(path, rate, "C3D POINT:RATE")
    unit_vals = list(params.get("UNITS", {}).get("value", []) or [])
    unit = str(unit_vals[0]).strip().lower() if unit_vals else ""
    warnings: list[str] = []
    scale = _UNIT_SCALE.get(unit)
    if scale is None:
        scale = 1.0
        warnings.append(f"C3D point unit {unit or 'not given'}: taken as mm")
    skip: set[str] = set()
    for key in _NOT_MARKERS:
        if key in params:
            skip |= {str(s).strip() for s in np.atleast_1d(params[key]["value"])}
    resid = c["data"].get("meta_points", {}).get("residuals")
    # a common "Subject:" prefix (Vicon) is dropped from marker names
    prefixes = {lab.split(":", 1)[0] for lab in labels if ":" in lab}
    strip = len(prefixes) == 1 and all(":" in lab for lab in labels)
    sensors: dict[str, np.ndarray] = {}
    for j, lab in enumerate(labels[: pts.shape[1]]):
        if lab in skip:
            continue
        name = lab.split(":", 1)[1] if strip else lab
        xyz = pts[:3, j, :].T * scale
        if resid is not None:
            r = np.asarray(resid)[0, j, :]
            xyz[r < 0] = np.nan
        sensors[name or f"M{j + 1}"] = np.ascontiguousarray(xyz)
    if not sensors:
        raise fail(path, "the C3D file has no markers")
    axes = {s: ("x", "y", "z") for s in sensors}
    first = int(c["header"]["points"].get("first_frame", 0))
    return RawRecording(sensors=sensors, axes=axes, rate=rate, t0=first / rate, source="c3d",
                        meta={"unit": unit or "mm"}, warnings=warnings)
