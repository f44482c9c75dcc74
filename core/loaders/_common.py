"""What every loader shares: the raw result, errors, time bases, padding, label checks."""

from __future__ import annotations

import math
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np

from ..errors import FormatError
from ..files import MAX_RECORDING_BYTES, excerpt, read_bounded
from ..mapping import ChannelMapping
from ..recording import Segment

#: Label times may exceed the signal by this much (s) before they count as outside it.
TIME_EPS = 1e-6


@dataclass
class RawRecording:
    """What a format reader returns before mapping and label checks.

    ``sensors``: name -> ``(N, k)`` float64 positions in mm (NaN = missing), one time base.
    ``phones`` / ``words``: None when the format carries no such labels (then a labels file
    beside the recording is looked for).
    ``source``: the key of the built-in mapping that suits it.
    """

    sensors: dict[str, np.ndarray]
    axes: dict[str, tuple[str, ...]]
    rate: float
    source: str
    t0: float = 0.0
    phones: list[Segment] | None = None
    words: list[Segment] | None = None
    audio: np.ndarray | None = None
    audio_rate: float | None = None
    labels_path: Path | None = None
    mapping: ChannelMapping | None = None
    meta: dict[str, str] = field(default_factory=dict)
    warnings: list[str] = field(default_factory=list)

    @property
    def n_frames(self) -> int:
        for a in self.sensors.values():
            return int(a.shape[0])
        return 0


def fail(path: Path, message: str) -> FormatError:
    """A FormatError naming ``path``; ``raise fail(path, "...")``."""
    return FormatError(message, path)  # UserError folds the message's whitespace


def read_bytes(path: Path, limit: int = MAX_RECORDING_BYTES, what: str = "recording",
               head: int | None = None) -> bytes:
    """The bytes of a regular file, at most ``limit`` of them (else a FormatError); with
    ``head``, only the first ``head`` bytes."""
    return read_bounded(path, limit, what, head)


def check_rate(path: Path, rate: object, what: str = "sampling rate") -> float:
    """A sampling rate (Hz) that is a finite positive number, else a FormatError."""
    try:
        r = float(rate)  # type: ignore[arg-type]
    except (TypeError, ValueError, OverflowError):
        raise fail(path, f"{what} is not a number") from None
    if not (math.isfinite(r) and r > 0):
        raise fail(path, f"{what} must be a finite positive number of Hz, not {r:g}")
    if r > 1e7:
        raise fail(path, f"{what} of {r:g} Hz is not plausible for a recording of movements")
    return r


def decode_text(path: Path, data: bytes, what: str = "text") -> str:
    """UTF-8 (with or without BOM) or UTF-16 with a BOM; anything else is a FormatError."""
    if data.startswith((b"\xff\xfe", b"\xfe\xff")):
        try:
            return data.decode("utf-16")
        except UnicodeDecodeError:
            raise fail(path, f"{what} claims UTF-16 (byte-order mark) but is not") from None
    try:
        return data.decode("utf-8-sig")
    except UnicodeDecodeError as exc:
        raise fail(path, f"{what} is not UTF-8 text (byte 0x{data[exc.start]:02x} at "
                   f"offset {exc.start}); save it as UTF-8") from None


def nice_rate(rate: float) -> float:
    """Round a rate measured from time stamps to the integer it almost is."""
    r = round(rate)
    return float(r) if r > 0 and abs(rate - r) <= 1e-6 * r else float(rate)


def rate_from_times(path: Path, t: np.ndarray, what: str = "time column") -> tuple[float, float]:
    """``(rate, t0)`` of evenly spaced time stamps; FormatError if they are not."""
    t_in = np.asarray(t)
    # time stamps stored as float32 (EST tracks) are rounded to a few ulp of their magnitude
    res = (float(np.finfo(t_in.dtype).eps) if t_in.dtype.kind == "f" else 0.0)
    t = t_in.astype(np.float64)
    if t.size < 2:
        raise fail(path, f"{what}: need at least 2 frames to know the sampling rate")
    if not np.isfinite(t).all():
        raise fail(path, f"{what} has missing or non-numeric times")
    d = np.diff(t)
    step = float(np.median(d))
    if not step > 0:
        raise fail(path, f"{what} does not increase")
    if (d <= 0).any():
        i = int(np.argmax(d <= 0))
        raise fail(path, f"{what} does not increase at frame {i + 2} ({t[i]:g} then {t[i + 1]:g})")
    rounding = 2.0 * res * float(np.abs(t).max()) if res > 1e-12 else 0.0  # 2 ulp
    if np.abs(d - step).max() > 0.01 * step + 1e-9 + rounding:
        raise fail(path, f"{what} is not evenly spaced (steps {d.min():g} to {d.max():g} s); "
                   "resample it to a constant rate first")
    # least-squares step over the whole column (robust to rounding of printed times)
    n = t.size
    step = float((t[-1] - t[0]) / (n - 1))
    return check_rate(path, nice_rate(1.0 / step), f"{what}: sampling rate"), float(t[0])


def blank_zero_padding(raw: RawRecording) -> tuple[list[str], list[str]]:
    """Leading/trailing frames where a sensor's coordinates are all exactly 0 become NaN
    (recorders pad with zeros; no real sensor sits exactly at the origin). A sensor that is
    zero throughout is dropped (an unconnected channel). Returns ``(warnings, dropped)``."""
    runs: dict[str, tuple[int, int]] = {}
    dropped: list[str] = []
    for name, a in list(raw.sensors.items()):
        if a.ndim != 2 or a.shape[1] < 2 or a.shape[0] == 0:
            continue
        zero = np.all(a == 0.0, axis=1)
        if zero.all():
            dropped.append(name)
            del raw.sensors[name]
            raw.axes.pop(name, None)
            continue
        head = int(np.argmax(~zero))
        tail = int(np.argmax(~zero[::-1]))
        if head or tail:
            a = a.copy()
            if head:
                a[:head] = np.nan
            if tail:
                a[a.shape[0] - tail:] = np.nan
            raw.sensors[name] = a
            runs[name] = (head, tail)
    warnings: list[str] = []
    if runs:
        groups: dict[tuple[int, int], list[str]] = {}
        for name, ht in runs.items():
            groups.setdefault(ht, []).append(name)
        n = raw.n_frames
        for (head, tail), names in groups.items():
            who = ("every sensor" if len(names) == len(raw.sensors) and len(groups) == 1
                   else "sensor(s) " + ", ".join(names))
            parts = []
            if head:
                parts.append(f"the first {head} frames ({head / raw.rate:.3f} s)")
            if tail:
                parts.append(f"the last {tail} frames ({tail / raw.rate:.3f} s, from "
                             f"{raw.t0 + (n - tail) / raw.rate:.3f} s)")
            warnings.append(f"{' and '.join(parts)} are zeros in {who} (padding); treated as "
                            "missing")
    return warnings, dropped


def check_segments(
    path: Path, segs: list[Segment], start: float, end: float, what: str
) -> tuple[list[Segment], list[str]]:
    """Validate labels against the signal ``[start, end]`` (s).

    Sorted by start. Zero-length segments are dropped with a warning; segments partly
    outside the signal are clipped with a warning; a segment entirely outside, one that ends
    before it starts, a non-finite time, or two segments that overlap are errors.
    """
    out: list[Segment] = []
    warnings: list[str] = []
    empty: list[str] = []
    for s in sorted(segs, key=lambda s: (s.start, s.end)):
        label = s.label
        if not (math.isfinite(s.start) and math.isfinite(s.end)):
            raise fail(path, f"{what} {excerpt(label)} has a non-finite time ({s.start}, {s.end})")
        if s.end < s.start - TIME_EPS:
            raise fail(path, f"{what} {excerpt(label)} ends before it starts "
                       f"({s.start:.4f} to {s.end:.4f} s)")
        if s.end - s.start <= TIME_EPS:
            empty.append(f"{excerpt(label)} at {s.start:.3f} s")
            continue
        if s.start >= end - TIME_EPS or s.end <= start + TIME_EPS:
            raise fail(path, f"{what} {excerpt(label)} {s.start:.3f}-{s.end:.3f} s lies outside "
                       f"the signal ({start:.3f}-{end:.3f} s)")
        a, b = s.start, s.end
        if a < start - TIME_EPS:
            warnings.append(f"{what} {excerpt(label)} {a:.3f}-{b:.3f} s starts before the signal "
                            f"({start:.3f} s); clipped")
            a = start
        if b > end + TIME_EPS:
            warnings.append(f"{what} {excerpt(label)} {a:.3f}-{b:.3f} s runs past the end of the "
                            f"signal ({end:.3f} s); clipped")
            b = end
        if out and a < out[-1].end - 1e-4:
            p = out[-1]
            raise fail(path, f"{what}s overlap: {excerpt(p.label)} {p.start:.3f}-{p.end:.3f} s and "
                       f"{excerpt(label)} {s.start:.3f}-{s.end:.3f} s")
        if out and a < out[-1].end:
            a = out[-1].end  # rounding of adjacent boundaries
        out.append(Segment(label, float(a), float(b)))
    if empty:
        shown = ", ".join(empty[:5]) + (f" and {len(empty) - 5} more" if len(empty) > 5 else "")
        warnings.append(f"dropped {len(empty)} empty (zero-length) {what}(s): {shown}")
    return out, warnings


def mono_float32(audio: np.ndarray) -> np.ndarray:
    a = np.asarray(audio)
    if a.ndim == 2:
        a = a[:, 0] if a.shape[1] <= a.shape[0] else a[0]
    return np.ascontiguousarray(a.reshape(-1), dtype=np.float32)
