"""CSV / TSV tables with a header row: a time column (``time``, ``time_s``, ``t``,
``time_ms``) or a rate given by the caller or a ``# rate = 200`` comment line, then one
column per sensor axis (``UL_x``, ``UL_z``) or per channel (``LO``, ``LO_mm``). Units come
from a suffix (``_mm``, ``_cm``, ``_m``, `` (mm)``, ``[cm]``); mm when there is none. Empty
cells and ``NaN``/``NA`` are missing samples."""

from __future__ import annotations

import re
from pathlib import Path
from typing import Any

import numpy as np

from ..files import excerpt, open_regular
from ..mapping import ChannelMapping, ChannelSpec
from ..params import CHANNELS
from ._common import (
    RawRecording,
    check_rate,
    decode_text,
    fail,
    nice_rate,
    rate_from_times,
    read_bytes,
)

FORMAT = "csv"
DESCRIPTION = "CSV/TSV table with a header row"
_UNIT = re.compile(r"^(?P<name>.*?)\s*(?:[\(\[](?P<u1>[^\)\]]*)[\)\]]|_(?P<u2>mm|cm|m|s|ms))$",
                   re.IGNORECASE)
_AXIS = re.compile(r"^(?P<sensor>.+?)[_.](?P<axis>[xyz])$", re.IGNORECASE)
_RATE = re.compile(r"^#\s*(?:sampling[ _]?)?rate(?:_hz)?\s*[:=]\s*"
                   r"(?P<r>[0-9.eE+-]+|[+-]?inf(?:inity)?|nan)", re.IGNORECASE)
_TIME_NAMES = {"time", "t", "times", "sec", "seconds", "ms"}
_MISSING = {"", "nan", "na", "n/a", "-", "null", "none"}
_LENGTH = {"mm": 1.0, "cm": 10.0, "m": 1000.0, "": 1.0}


def _split_unit(col: str) -> tuple[str, str]:
    m = _UNIT.match(col.strip())
    if m and m["name"]:
        return m["name"].strip(), (m["u1"] or m["u2"] or "").strip().lower()
    return col.strip(), ""


def _delimiter(line: str) -> str | None:
    for d in ("\t", ",", ";"):
        if d in line:
            return d
    return None


def sniff(lines: list[str]) -> bool:
    """A header of at least two names, then a row of numbers (or missing cells)."""
    rows = [ln for ln in lines if ln.strip() and not ln.lstrip().startswith("#")][:2]
    if len(rows) < 2:
        return False
    delim = _delimiter(rows[0])
    head = rows[0].split(delim) if delim else rows[0].split()
    cells = rows[1].split(delim) if delim else rows[1].split()
    if len(head) < 2 or len(cells) != len(head):
        return False
    for c in cells:
        c = c.strip().strip('"')
        if c.lower() in _MISSING:
            continue
        try:
            float(c)
        except ValueError:
            return False
    return True


_HEAD_BYTES = 1 << 20


def _header(path: Path, lines: list[str]) -> tuple[int, float | None]:
    """The index of the header row among ``lines`` and the rate of a ``# rate =`` comment."""
    comment_rate = None
    i = 0
    while i < len(lines) and (not lines[i].strip() or lines[i].lstrip().startswith("#")):
        m = _RATE.match(lines[i].strip())
        if m:
            try:
                comment_rate = float(m["r"])
            except ValueError:
                pass
        i += 1
    if i >= len(lines):
        raise fail(path, "the table has no header row")
    return i, comment_rate


def _fast_table(path: Path | list[str], skip: int, delim: str | None, width: int
                ) -> np.ndarray | None:
    """The table's numbers read by numpy in C (no row-by-row Python), from its file or its
    decoded lines, or None when the table has anything numpy does not read (missing cells,
    ragged rows): then the careful reader says what is wrong."""
    import warnings

    try:
        with warnings.catch_warnings():
            warnings.simplefilter("ignore")
            data = np.loadtxt(path, delimiter=delim, comments="#", skiprows=skip,
                              encoding="utf-8-sig", ndmin=2, quotechar='"', dtype=np.float64)
    except (ValueError, UnicodeDecodeError, IndexError):
        return None
    if data.ndim != 2 or data.shape[0] == 0 or data.shape[1] != width:
        return None
    return data


def _slow_table(path: Path, lines: list[str], i: int, delim: str | None,
                header: list[str]) -> np.ndarray:
    rows = []
    for n, line in enumerate(lines[i + 1:], start=i + 2):
        if not line.strip() or line.lstrip().startswith("#"):
            continue
        cells = line.split(delim) if delim else line.split()
        if len(cells) != len(header):
            raise fail(path, f"line {n} has {len(cells)} fields, the header {len(header)} "
                       "(mismatched lengths or a truncated file)")
        rows.append((n, cells))
    if not rows:
        raise fail(path, "the table has a header but no data rows")
    data = np.empty((len(rows), len(header)), dtype=np.float64)
    for r, (n, cells) in enumerate(rows):
        for c, cell in enumerate(cells):
            cell = cell.strip().strip('"')
            if cell.lower() in _MISSING:
                data[r, c] = np.nan
                continue
            try:
                data[r, c] = float(cell)
            except ValueError:
                raise fail(path, f"line {n}, column {excerpt(header[c])}: {excerpt(cell)} is "
                           "not a number") from None
    return data


def read(path: Path, *, rate: float | None = None, **_: Any) -> RawRecording:
    head = read_bytes(path, _HEAD_BYTES) if path.stat().st_size <= _HEAD_BYTES else None
    data = None
    if head is None:  # a large table: the header from its first megabyte, numbers by numpy
        with open_regular(path, "recording") as (fh, _size):
            first = fh.read(_HEAD_BYTES)
        if not first.startswith((b"\xff\xfe", b"\xfe\xff")):
            cut = first.rfind(b"\n")
            head_text = decode_text(path, first[: cut + 1] if cut >= 0 else first, "table")
            head_lines = head_text.splitlines()
            i, comment_rate = _header(path, head_lines)
            if i < len(head_lines) - 1 and "\r" not in head_text.replace("\r\n", ""):
                delim = _delimiter(head_lines[i])
                header = [h.strip().strip('"') for h in
                          (head_lines[i].split(delim) if delim else head_lines[i].split())]
                data = _fast_table(path, i + 1, delim, len(header))
    if data is None:
        text = decode_text(path, head if head is not None else read_bytes(path), "table")
        lines = text.splitlines()
        i, comment_rate = _header(path, lines)
        delim = _delimiter(lines[i])
        header = [h.strip().strip('"') for h in
                  (lines[i].split(delim) if delim else lines[i].split())]
    if len(set(header)) != len(header):
        dup = sorted({h for h in header if header.count(h) > 1})
        raise fail(path, f"the header repeats column(s) {', '.join(excerpt(d) for d in dup)}")
    if data is None and head is not None and i < len(lines) - 1:
        data = _fast_table(lines, i + 1, delim, len(header))  # a small table: numpy too
    if data is None:
        data = _slow_table(path, lines, i, delim, header)
    names_units = [_split_unit(h) for h in header]
    tcol = next((j for j, (nm, u) in enumerate(names_units)
                 if nm.lower() in _TIME_NAMES or (nm.lower() == "time" and u in ("s", "ms"))),
                None)
    warnings: list[str] = []
    if tcol is not None:
        t = data[:, tcol]
        if names_units[tcol][1] == "ms" or names_units[tcol][0].lower() == "ms":
            t = t / 1000.0
        got_rate, t0 = rate_from_times(path, t, f"time column {header[tcol]!r}")
        if rate is not None and abs(got_rate - rate) > 1e-6 * rate:
            warnings.append(f"the time column gives {got_rate:g} Hz, not the {rate:g} Hz "
                            "asked for; the time column is used")
        rate = got_rate
    else:
        rate = rate if rate is not None else comment_rate
        t0 = 0.0
        if rate is None:
            raise fail(path, "no time column (time, time_s, t, time_ms) and no sampling rate: "
                       "add a time column or give the rate")
        rate = check_rate(path, rate)
    groups: dict[str, dict[str, tuple[int, float]]] = {}  # sensor -> axis -> (column, scale)
    skipped = []
    for j, (nm, unit) in enumerate(names_units):
        if j == tcol:
            continue
        if unit not in _LENGTH:
            skipped.append(header[j])
            continue
        m = _AXIS.match(nm)
        sensor, axis = (m["sensor"], m["axis"].lower()) if m else (nm, "v")
        groups.setdefault(sensor, {})[axis] = (j, _LENGTH[unit])
    if skipped:
        warnings.append(f"column(s) {', '.join(skipped)} are not in a length unit; left out")
    if not groups:
        raise fail(path, "the table has no data columns")
    sensors, axes = {}, {}
    for sensor, cols in groups.items():
        order = tuple(sorted(cols, key=lambda a: "xyzv".index(a)))
        block = data[:, [cols[a][0] for a in order]]  # one copy per sensor, scaled in place
        scales = np.array([cols[a][1] for a in order])
        if (scales != 1.0).any():
            block *= scales
        sensors[sensor] = block
        axes[sensor] = order
    del data
    direct = [c for c in CHANNELS if c in sensors and axes[c] == ("v",)]
    mapping = None
    source = "generic"
    if direct:
        source = "csv"
        mapping = ChannelMapping(name="csv", description="columns named after the channels",
                                 channels={c: ChannelSpec(c, "v") for c in direct})
    return RawRecording(sensors=sensors, axes=axes, rate=nice_rate(float(rate)), t0=t0,
                        source=source, mapping=mapping, warnings=warnings,
                        meta={"delimiter": {"\t": "tab", ",": "comma", ";": "semicolon",
                                            None: "whitespace"}[delim]})
