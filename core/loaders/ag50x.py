"""Carstens AG50x ``.pos`` files: a text header (``AG50xDATA_V00x``, its length in bytes on
the second line, ``key=value`` lines) and little-endian float32 frames of every channel's
7 values (x, y, z in mm, phi, theta, rms, extra). Channels have no names in the file: they
are ``CH1`` ... ``CHn``; a mapping's aliases say which is which."""

from __future__ import annotations

from pathlib import Path
from typing import Any

import numpy as np

from ._common import RawRecording, check_rate, fail, read_bytes

FORMAT = "ag50x"
DESCRIPTION = "Carstens AG50x .pos (AG50xDATA_V00x header, float32)"
_MAGIC = b"AG50xDATA_V"
_VALUES = 7


def sniff(head: bytes) -> bool:
    return head.startswith(_MAGIC)


def read(path: Path, **_: Any) -> RawRecording:
    data = read_bytes(path)
    lines = data[:64].split(b"\n")
    if len(lines) < 2:
        raise fail(path, "AG50x header is cut short (no header length line)")
    version = lines[0].decode("ascii", errors="replace").strip()
    try:
        hlen = int(lines[1].strip())
    except ValueError:
        raise fail(path, "AG50x header: the second line must give the header length in "
                   "bytes") from None
    if not len(lines[0]) + 1 < hlen <= len(data):
        raise fail(path, f"AG50x header length {hlen} does not fit the file ({len(data)} bytes)")
    try:
        header_text = data[:hlen].decode("ascii")
    except UnicodeDecodeError:
        raise fail(path, "AG50x header is not ASCII text") from None
    fields: dict[str, str] = {}
    for line in header_text.splitlines()[2:]:
        if "=" in line:
            k, v = line.split("=", 1)
            fields[k.strip()] = v.strip()
    try:
        n_chan = int(fields["NumberOfChannels"])
        rate = float(fields["SamplingFrequencyHz"])
    except KeyError as exc:
        raise fail(path, f"AG50x header lacks {exc.args[0]}") from None
    except ValueError:
        raise fail(path, "AG50x header: NumberOfChannels/SamplingFrequencyHz are not "
                   "numbers") from None
    if not 0 < n_chan <= 4096:
        raise fail(path, f"AG50x header: {n_chan} channels")
    rate = check_rate(path, rate, "AG50x header: SamplingFrequencyHz")
    body = data[hlen:]
    frame = n_chan * _VALUES * 4
    if len(body) == 0:
        raise fail(path, "AG50x file has a header but no frames")
    if len(body) % frame:
        raise fail(path, f"AG50x data is {len(body)} bytes, not a whole number of "
                   f"{frame}-byte frames ({n_chan} channels x {_VALUES} float32): truncated?")
    arr = np.frombuffer(body, dtype="<f4").reshape(-1, n_chan, _VALUES).astype(np.float64)
    sensors = {f"CH{c + 1}": np.ascontiguousarray(arr[:, c, :3]) for c in range(n_chan)}
    axes = {s: ("x", "y", "z") for s in sensors}
    meta = {"version": version}
    for k in ("recorded", "sweepsaver.version", "calcpos.version"):
        if k in fields:
            meta[k] = fields[k]
    return RawRecording(sensors=sensors, axes=axes, rate=rate, source="ag501", meta=meta)
