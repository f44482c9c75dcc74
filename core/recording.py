"""One recording type for every source: sensors, mapped channels, labels, audio, rest values.

Every loader (``core.loaders``) returns a :class:`Recording`. Times are in seconds, positions
in mm; NaN marks a missing sample (a dropout, a break, the EMU bundles' zero padding), and
stays NaN: errors are computed over the finite samples only (:meth:`Recording.valid`).
"""

from __future__ import annotations

import dataclasses
import hashlib
import math
from collections.abc import Iterable, Mapping
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import numpy as np

from .errors import UserError
from .files import MAX_RECORDING_BYTES, open_regular
from .labels import REST, LabelMap
from .mapping import ChannelMapping
from .params import CHANNELS


@dataclass
class Segment:
    """A labelled interval (phone or word), in seconds."""

    label: str
    start: float
    end: float

    @property
    def duration(self) -> float:
        return self.end - self.start

    @property
    def mid(self) -> float:
        return 0.5 * (self.start + self.end)

    def to_json(self) -> dict[str, Any]:
        return {"label": self.label, "start": self.start, "end": self.end}

    @classmethod
    def from_json(cls, data: Mapping[str, Any]) -> Segment:
        return cls(str(data["label"]), float(data["start"]), float(data["end"]))


def is_rest(label: str, label_map: LabelMap | None = None) -> bool:
    """Whether ``label`` belongs to the rest class under ``label_map`` (default map if None)."""
    lm = label_map if label_map is not None else LabelMap()
    return lm(label) == REST


def speech_rate(phones: Iterable[Segment], label_map: LabelMap | None = None) -> float | None:
    """Phones per second over the non-rest phones (their count over their total duration),
    or None when there are none."""
    lm = label_map if label_map is not None else LabelMap()
    rest: dict[str, bool] = {}  # one lookup per distinct label
    count, total = 0, 0.0
    for s in phones:
        r = rest.get(s.label)
        if r is None:
            r = rest[s.label] = lm(s.label) == REST
        if not r:
            count += 1
            total += s.end - s.start
    if not count or total <= 0:
        return None
    return count / total


def recording_speech_rate(recording: Any, label_map: LabelMap | None = None) -> float | None:
    """The speech rate the model takes for a recording (anything with ``phones`` and
    ``rate_override``), in phones/s: the user's ``rate_override`` if set, else the rate of its
    non-rest phones under ``label_map``. The one place that decides."""
    if recording.rate_override is not None:
        return float(recording.rate_override)
    return speech_rate(recording.phones, label_map)


def rate_text(recording: Recording) -> str | None:
    """The recording's speech rate for a report: ``"17.5 phones/s (set by the user; 12.3 from
    the labels)"`` or ``"12.3 phones/s (non-rest phones)"``; None without a rate."""
    labels = recording.labels_rate
    if recording.rate_override is not None:
        told = "no non-rest phones in the labels" if labels is None else (
            f"{labels:.1f} from the labels")
        return f"{recording.rate_override:.1f} phones/s (set by the user; {told})"
    return None if labels is None else f"{labels:.1f} phones/s (non-rest phones)"


#: the highest speech rate a user may set (phones/s), as for a preset's ``rate_ref``
MAX_SPEECH_RATE = 1e3


def check_speech_rate(value: Any) -> float:
    """A user-set speech rate as a float; ValueError unless it is a number in
    (0, :data:`MAX_SPEECH_RATE`] phones/s."""
    if isinstance(value, bool) or not isinstance(value, (int, float, np.floating, np.integer)):
        raise ValueError(f"the speech rate must be a number of phones/s, not {value!r}")
    v = float(value)
    if not (math.isfinite(v) and 0 < v <= MAX_SPEECH_RATE):
        raise ValueError(f"the speech rate must be a positive number of phones/s up to "
                         f"{MAX_SPEECH_RATE:g}, not {v:g}")
    return v


def file_checksum(path: str | Path) -> str:
    """Hex SHA-256 of a file's bytes. Only a regular file is read, and only as many bytes as
    its size (UserError for a FIFO, a device, a folder or a file over the size limit)."""
    h = hashlib.sha256()
    with open_regular(path, "recording") as (fh, size):
        if size > MAX_RECORDING_BYTES:
            raise UserError(f"too large for a recording ({size:,} bytes)", path)
        left = size
        while left > 0:
            block = fh.read(min(left, 1 << 20))
            if not block:
                break
            h.update(block)
            left -= len(block)
    return h.hexdigest()


@dataclass(eq=False)
class Recording:
    """A recording read from any source.

    ``channels``: the mapped articulatory channels (keys from ``core.params.CHANNELS``, mm,
    float64, NaN = missing), all on one time base: ``times = t0 + arange(n_frames) / rate``.
    ``sensors``: raw sensor name -> ``(N, k)`` positions in mm with axis names in
    ``sensor_axes`` (``("x", "y", "z")`` for most sources, ``("v",)`` for a single value).
    ``phones`` / ``words``: raw labels (the label map is applied by the model), validated
    against the signal by the loader. ``rest``: the effective rest value per channel: the
    user's ``rest_override`` where given, else ``rest_default`` (the median over the frames
    inside rest-class phones, or over the whole recording when there are none).
    ``rate_override``: the speech rate (phones/s) the user set, which the model takes instead
    of the rate of the labels (None = from the labels; see :func:`recording_speech_rate`).
    ``lowpass`` / ``raw``: the low-pass filter its channels and sensors went through, and
    the recording before it (None: raw; see :func:`core.conditioning.filtered_recording`).
    ``warnings``: everything the loader, the mapping and the rest computation noticed.
    """

    path: Path
    format: str
    rate: float
    t0: float = 0.0
    channels: dict[str, np.ndarray] = field(default_factory=dict)
    units: dict[str, str] = field(default_factory=dict)
    phones: list[Segment] = field(default_factory=list)
    words: list[Segment] = field(default_factory=list)
    audio: np.ndarray | None = None
    audio_rate: float | None = None
    sensors: dict[str, np.ndarray] = field(default_factory=dict)
    sensor_axes: dict[str, tuple[str, ...]] = field(default_factory=dict)
    mapping: ChannelMapping = field(default_factory=ChannelMapping)
    rest_override: dict[str, float] = field(default_factory=dict)
    rate_override: float | None = None
    label_map: LabelMap | Mapping[str, Any] | None = None
    labels_path: Path | None = None
    source: str = ""
    meta: dict[str, str] = field(default_factory=dict)
    lowpass: Any = None  # the core.conditioning.LowPass applied to channels and sensors
    raw: Recording | None = field(default=None, repr=False)  # the unfiltered recording
    load_warnings: list[str] = field(default_factory=list)
    mapping_warnings: list[str] = field(default_factory=list)
    # computed
    rest_default: dict[str, float] = field(init=False)
    rest: dict[str, float] = field(init=False)
    warnings: list[str] = field(init=False)

    def __post_init__(self) -> None:
        self.path = Path(self.path)
        if isinstance(self.label_map, Mapping):
            self.label_map = LabelMap.from_json(self.label_map)
        self.rate = float(self.rate)
        if not (self.rate > 0 and np.isfinite(self.rate)):
            raise ValueError(f"{self.path}: sampling rate must be positive, got {self.rate}")
        if self.rate_override is not None:
            self.rate_override = check_speech_rate(self.rate_override)
        chans = {}
        for c in CHANNELS:
            if c in self.channels:
                chans[c] = np.asarray(self.channels[c], dtype=np.float64)
        extra = [c for c in self.channels if c not in CHANNELS]
        if extra:
            raise ValueError(f"{self.path}: unknown channel(s) {', '.join(extra)}")
        lengths = {a.shape for a in chans.values()}
        if len(lengths) > 1:
            raise ValueError(f"{self.path}: channels have different lengths {sorted(lengths)}")
        self.channels = chans
        self.units = {c: self.units.get(c, "mm") for c in chans}
        rest_default, rest_warnings = compute_rest(
            self.channels, self.times, self.phones, self.label_map, self.rest_override)
        self.rest_default = rest_default
        self.rest = {c: float(self.rest_override.get(c, rest_default[c])) for c in chans}
        self.warnings = [*self.load_warnings, *self.mapping_warnings, *rest_warnings]

    # -- time base ------------------------------------------------------------------------
    @property
    def n_frames(self) -> int:
        for a in self.channels.values():
            return int(a.shape[0])
        for a in self.sensors.values():
            return int(a.shape[0])
        return 0

    @property
    def times(self) -> np.ndarray:
        """Time of every frame (s)."""
        return self.t0 + np.arange(self.n_frames) / self.rate

    @property
    def duration(self) -> float:
        """Length of the signal (s): ``n_frames / rate``."""
        return self.n_frames / self.rate

    @property
    def end(self) -> float:
        """Time where the signal ends (s): ``t0 + duration``."""
        return self.t0 + self.duration

    # -- data helpers ---------------------------------------------------------------------
    def valid(self, channel: str) -> np.ndarray:
        """Boolean mask of the finite samples of ``channel`` (the ones errors count)."""
        return np.isfinite(self.channels[channel])

    def frames_in(self, seg: Segment) -> slice:
        """The frames whose times fall in ``[seg.start, seg.end)``."""
        lo = int(np.ceil((seg.start - self.t0) * self.rate - 1e-9))
        hi = int(np.ceil((seg.end - self.t0) * self.rate - 1e-9))
        n = self.n_frames
        return slice(min(max(lo, 0), n), min(max(hi, 0), n))

    @property
    def speech_rate(self) -> float | None:
        """The recording's speech rate (phones/s) under its own label map: the user's
        :attr:`rate_override` if set, else from its labels."""
        return recording_speech_rate(self, self.label_map)

    @property
    def labels_rate(self) -> float | None:
        """Phones per second over the non-rest phones under the recording's label map."""
        return speech_rate(self.phones, self.label_map)

    def checksum(self) -> str:
        """Hex SHA-256 of the recording file's bytes (as sessions store it)."""
        return file_checksum(self.path)

    # -- derived recordings ---------------------------------------------------------------
    def remap(self, mapping: ChannelMapping | Mapping | str) -> Recording:
        """A copy whose channels are recomputed from the sensors with ``mapping`` (an object,
        its JSON form or a built-in name). Rest overrides of channels that remain are kept."""
        from .mapping import resolve_mapping

        mp = resolve_mapping(mapping, self.source or "generic")
        channels, warnings = mp.apply(self.sensors, self.sensor_axes)
        overrides = {c: v for c, v in self.rest_override.items() if c in channels}
        return dataclasses.replace(self, channels=channels, mapping=mp,
                                   mapping_warnings=warnings, rest_override=overrides,
                                   units={c: "mm" for c in channels})

    def masked(self, keep: np.ndarray) -> Recording:
        """A copy whose channels are missing (NaN) on the frames where ``keep`` is False, with
        this recording's rest values (so a part of a recording is judged against the same
        rest as the whole)."""
        keep = np.asarray(keep, bool)
        if keep.shape != (self.n_frames,):
            raise ValueError(f"{self.path}: a frame mask of {keep.shape} for "
                             f"{self.n_frames} frames")
        channels = {c: np.where(keep, v, np.nan) for c, v in self.channels.items()}
        return dataclasses.replace(self, channels=channels, rest_override=dict(self.rest))

    def with_rest(self, overrides: Mapping[str, float] | None) -> Recording:
        """A copy whose rest overrides are ``overrides`` (replacing the current ones; ``{}``
        or None returns to the defaults). Channels the recording lacks are ignored."""
        clean = {str(c): float(v) for c, v in (overrides or {}).items()
                 if c in self.channels and v is not None and np.isfinite(v)}
        return dataclasses.replace(self, rest_override=clean)

    def with_rate(self, rate: float | None) -> Recording:
        """A copy whose speech rate is set by the user to ``rate`` phones/s (None: from the
        labels again)."""
        return dataclasses.replace(self, rate_override=rate)

    def with_label_map(self, label_map: LabelMap | None) -> Recording:
        """A copy whose default rest values use ``label_map`` to find the rest segments."""
        return dataclasses.replace(self, label_map=label_map)

    def summary(self) -> dict[str, Any]:
        """A JSON-serialisable description (what ``coartic inspect --json`` prints)."""
        chans = {}
        for c, a in self.channels.items():
            fin = a[np.isfinite(a)]
            chans[c] = {
                "unit": self.units.get(c, "mm"),
                "from": self.mapping.describe(c),
                "min": float(fin.min()) if fin.size else None,
                "max": float(fin.max()) if fin.size else None,
                "rest": self.rest[c],
                "rest_overridden": c in self.rest_override,
                "missing": int(a.size - fin.size),
            }
        return {
            "path": str(self.path),
            "format": self.format,
            "source": self.source,
            "rate_hz": self.rate,
            "t0_s": self.t0,
            "n_frames": self.n_frames,
            "duration_s": self.duration,
            "audio_rate_hz": self.audio_rate,
            "audio_duration_s": (None if self.audio is None or not self.audio_rate
                                 else len(self.audio) / self.audio_rate),
            "mapping": self.mapping.name,
            "sensors": {s: list(self.sensor_axes.get(s, ())) for s in self.sensors},
            "channels": chans,
            "phones": [s.to_json() for s in self.phones],
            "words": [s.to_json() for s in self.words],
            "speech_rate_per_s": self.speech_rate,
            "speech_rate_set_by_user": self.rate_override is not None,
            "labels_rate_per_s": self.labels_rate,
            "labels_path": None if self.labels_path is None else str(self.labels_path),
            "meta": dict(self.meta),
            "warnings": list(self.warnings),
        }


def compute_rest(
    channels: Mapping[str, np.ndarray],
    times: np.ndarray,
    phones: Iterable[Segment],
    label_map: LabelMap | None = None,
    overridden: Iterable[str] = (),
) -> tuple[dict[str, float], list[str]]:
    """Default rest value per channel: the median over the frames inside rest-class phones;
    the median over the whole recording when there are none (with a warning, except for the
    ``overridden`` channels, whose rest the user set)."""
    overridden = set(overridden)
    phones = list(phones)
    rest = {lab: is_rest(lab, label_map) for lab in {s.label for s in phones}}  # once each
    mask = np.zeros(times.shape, dtype=bool)
    n_rest = 0
    for seg in phones:
        if rest[seg.label]:
            n_rest += 1
            mask |= (times >= seg.start - 1e-9) & (times < seg.end - 1e-9)
    out: dict[str, float] = {}
    warnings: list[str] = []
    fallback: list[str] = []
    for c, a in channels.items():
        vals = a[mask] if n_rest else a[:0]
        vals = vals[np.isfinite(vals)]
        if vals.size == 0:
            if c not in overridden:
                fallback.append(c)
            vals = a[np.isfinite(a)]
        out[c] = float(np.median(vals)) if vals.size else 0.0
    if fallback:
        why = ("no rest segments (silence/pause labels)" if n_rest == 0
               else "no valid samples inside the rest segments")
        warnings.append(f"rest: {why} for {', '.join(fallback)}; rest value = median over "
                        "the whole recording")
    return out, warnings
