"""Talking-head formats out: trajectories CSV, MPEG-4 FAP files, Live Link Face CSV (ARKit).

:func:`animate` samples a preset's trajectories of a phone sequence at a frame rate (frame k
at ``start + k / fps``); :func:`render` turns them into the bytes of one format (with the
warnings naming what the format cannot express); :func:`export` does both and writes the
file atomically. Which channel drives which FAP or blendshape, with what sign and scale, is
data: ``core/data/fap_mapping.json`` and ``core/data/arkit_mapping.json`` (SPEC section 6;
units, scaling and defaults in docs/formats.md). The text is built by array operations
(:mod:`core.tabletext`), not row by row.
"""

from __future__ import annotations

from collections.abc import Mapping, Sequence
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import numpy as np

from .errors import FormatError, UserError
from .files import write_atomic
from .jsonio import read_json_file
from .labels import REST
from .params import CHANNELS
from .preset import Preset
from .recording import Segment
from .recording import speech_rate as labels_rate
from .synthesis import trajectories
from .tabletext import Cell, Const, Fixed, Int, table_text

DATA = Path(__file__).resolve().parent / "data"
FAP_MAPPING_FILE = DATA / "fap_mapping.json"
ARKIT_MAPPING_FILE = DATA / "arkit_mapping.json"

FORMATS = ("csv", "fap", "livelink")

#: MPEG-4 FAPs 1-68; 1 (viseme) and 2 (expression) are never written.
N_FAPS = 68
#: horizontal FAPs, in mouth-width units (MW0 / 1024); every other one in MNS0 / 1024
HORIZONTAL_FAPS = frozenset({6, 7, 53, 54})
#: default export settings (mm): an adult's mouth-nose separation and mouth width
DEFAULT_MNS0_MM = 30.0
DEFAULT_MW0_MM = 50.0

#: ARKit's 52 blendshapes in Apple's order, as Live Link Face names its CSV columns.
ARKIT_SHAPES: tuple[str, ...] = (
    "EyeBlinkLeft", "EyeLookDownLeft", "EyeLookInLeft", "EyeLookOutLeft", "EyeLookUpLeft",
    "EyeSquintLeft", "EyeWideLeft", "EyeBlinkRight", "EyeLookDownRight", "EyeLookInRight",
    "EyeLookOutRight", "EyeLookUpRight", "EyeSquintRight", "EyeWideRight", "JawForward",
    "JawRight", "JawLeft", "JawOpen", "MouthClose", "MouthFunnel", "MouthPucker", "MouthRight",
    "MouthLeft", "MouthSmileLeft", "MouthSmileRight", "MouthFrownLeft", "MouthFrownRight",
    "MouthDimpleLeft", "MouthDimpleRight", "MouthStretchLeft", "MouthStretchRight",
    "MouthRollLower", "MouthRollUpper", "MouthShrugLower", "MouthShrugUpper", "MouthPressLeft",
    "MouthPressRight", "MouthLowerDownLeft", "MouthLowerDownRight", "MouthUpperUpLeft",
    "MouthUpperUpRight", "BrowDownLeft", "BrowDownRight", "BrowInnerUp", "BrowOuterUpLeft",
    "BrowOuterUpRight", "CheekPuff", "CheekSquintLeft", "CheekSquintRight", "NoseSneerLeft",
    "NoseSneerRight", "TongueOut",
)
LIVELINK_ROTATIONS: tuple[str, ...] = (
    "HeadYaw", "HeadPitch", "HeadRoll", "LeftEyeYaw", "LeftEyePitch", "LeftEyeRoll",
    "RightEyeYaw", "RightEyePitch", "RightEyeRoll",
)
LIVELINK_HEADER: tuple[str, ...] = (
    "Timecode", "BlendShapeCount", *ARKIT_SHAPES, *LIVELINK_ROTATIONS)


# -- sampling ----------------------------------------------------------------------------

@dataclass
class Animation:
    """Trajectories sampled at ``fps``: frame k at ``times[k] = times[0] + k / fps``.

    ``channels``: displacements from rest (mm); ``rest``: what the CSV adds to give absolute
    positions (empty = displacements); ``pose``: the rest pose (:func:`rest_pose`), from which
    the talking-head formats move the face (:meth:`face`)."""

    times: np.ndarray
    fps: float
    channels: dict[str, np.ndarray]
    units: dict[str, str]
    preset: Preset
    name: str = "coartic"
    rest: dict[str, float] = field(default_factory=dict)
    pose: dict[str, float] = field(default_factory=dict)

    def face(self, channel: str) -> np.ndarray:
        """The channel's displacement from the rest pose (mm): what moves the face, so that
        a pause is the neutral face."""
        return self.channels[channel] - self.pose.get(channel, 0.0)


def rest_pose(preset: Preset, channels: Sequence[str], speech_rate: float | None = None
              ) -> dict[str, float]:
    """Per channel the trajectory in a long pause (mm): the rest class's target (at the speech
    rate) through the preset's speaker profile. Zero for a preset whose rest target is 0 and
    which has no profile; otherwise the level of the pauses a fit found beside the recordings'
    rest values (the rest target, a speaker's offset), which is no movement of the face."""
    if not channels:
        return {}
    T = preset.channels_segment_params([REST], list(channels), speech_rate)["T"][:, 0]
    return {c: float(preset.speaker_channel(c).apply(np.asarray(t)))
            for c, t in zip(channels, T, strict=True)}


def frame_times(start: float, end: float, fps: float) -> np.ndarray:
    """Frame instants from ``start`` to ``end`` inclusive (within half a frame), 1 / fps apart."""
    if not (np.isfinite(fps) and fps > 0):
        raise UserError(f"the frame rate must be a positive number of frames per second, "
                        f"not {fps}")
    n = int(np.floor((end - start) * fps + 0.5)) + 1
    return start + np.arange(n) / fps


def animate(
    preset: Preset, phones: Sequence[Segment], fps: float,
    channels: Sequence[str] | None = None, *, name: str = "coartic",
    rest: Mapping[str, float] | None = None, speech_rate: float | None = None,
) -> Animation:
    """The preset's trajectories of ``phones`` (segments in time order) at ``fps`` frames per
    second, from the first phone's start to the last one's end. The speech rate sets the
    targets through ``T_rate`` / ``rate_ref`` (SPEC section 1): ``speech_rate`` (phones/s, a
    recording's rate as the user set it), else the phones' own."""
    if not phones:
        raise UserError("no phone segments to synthesise")
    chans = list(channels) if channels else preset.channel_names()
    if not chans:
        raise UserError("the preset has no channels")
    unknown = [c for c in chans if c not in CHANNELS]
    if unknown:
        raise UserError(f"unknown channel(s) {', '.join(unknown)} (known: {', '.join(CHANNELS)})")
    times = frame_times(phones[0].start, phones[-1].end, fps)
    rate = labels_rate(phones, preset.label_map) if speech_rate is None else speech_rate
    f = trajectories(preset, phones, times, chans, speech_rate=rate)
    units = {c: preset.channels.get(c, {}).get("unit", "mm") for c in chans}
    return Animation(times, float(fps), f, units, preset, name, dict(rest or {}),
                     rest_pose(preset, chans, rate))


# -- text building -------------------------------------------------------------------------

# -- CSV -------------------------------------------------------------------------------------

def csv_text(anim: Animation) -> str:
    """``time_s`` and one column per channel (``LO_mm``), 6 decimals."""
    header = ",".join(["time_s"] + [f"{c}_{anim.units[c]}" for c in anim.channels])
    cols = [anim.times] + [v + anim.rest.get(c, 0.0) for c, v in anim.channels.items()]
    cells: list[Cell] = []
    for v in cols:
        cells += [Fixed(v, 6), Const(",")]
    cells[-1] = Const("\n")
    return header + "\n" + table_text(cells, anim.times.size)


# -- mappings --------------------------------------------------------------------------------

@dataclass(frozen=True)
class Drive:
    """One channel's contribution to one FAP or blendshape."""

    channel: str
    target: str  # FAP number as text, or the blendshape's name
    scale: float = 1.0
    sign: int = 1
    full_mm: float | None = None  # blendshapes: the channel value (x sign) that gives 1
    unless: str | None = None  # only when this channel is not written


@dataclass(frozen=True)
class OutputMapping:
    kind: str  # "fap" or "arkit"
    drives: tuple[Drive, ...]
    source: str

    def channels(self) -> set[str]:
        return {d.channel for d in self.drives}

    def active(self, channels: Sequence[str]) -> list[Drive]:
        have = set(channels)
        return [d for d in self.drives
                if d.channel in have and (d.unless is None or d.unless not in have)]


_MAPPING_FORMATS = {"fap": "coartic-fap-mapping", "arkit": "coartic-arkit-mapping"}


def _num(v: Any, where: str) -> float:
    if isinstance(v, bool) or not isinstance(v, (int, float)) or not np.isfinite(v):
        raise ValueError(f"{where} must be a finite number, not {v!r}")
    return float(v)


def mapping_from_json(data: Any, kind: str, source: str = "mapping") -> OutputMapping:
    """Validate a FAP (``kind="fap"``) or ARKit (``"arkit"``) mapping object."""
    fmt = _MAPPING_FORMATS[kind]
    if not isinstance(data, Mapping) or data.get("format", fmt) != fmt:
        raise ValueError(f"not a {fmt} object")
    chans = data.get("channels")
    if not isinstance(chans, Mapping):
        raise ValueError("'channels' must map channel names to lists of entries")
    drives = []
    for ch, entries in chans.items():
        if ch not in CHANNELS:
            raise ValueError(f"unknown channel {ch!r} (known: {', '.join(CHANNELS)})")
        if not isinstance(entries, list):
            raise ValueError(f"channels.{ch} must be a list of entries")
        for i, e in enumerate(entries):
            where = f"channels.{ch}[{i}]"
            if not isinstance(e, Mapping):
                raise ValueError(f"{where} must be an object")
            unless = e.get("unless")
            if unless is not None and unless not in CHANNELS:
                raise ValueError(f"{where}.unless: unknown channel {unless!r}")
            scale = _num(e.get("scale", 1.0), f"{where}.scale")
            if kind == "fap":
                fap = e.get("fap")
                if isinstance(fap, bool) or not isinstance(fap, int) or not 3 <= fap <= N_FAPS:
                    raise ValueError(f"{where}.fap must be a FAP number 3-{N_FAPS}, not {fap!r}")
                drives.append(Drive(ch, str(fap), scale, 1, None, unless))
            else:
                shape = e.get("shape")
                if shape not in ARKIT_SHAPES:
                    raise ValueError(f"{where}.shape {shape!r} is not an ARKit blendshape name")
                sign = e.get("sign", 1)
                if sign not in (1, -1) or isinstance(sign, bool):
                    raise ValueError(f"{where}.sign must be 1 or -1")
                full = e.get("full_mm")
                if full is not None and not _num(full, f"{where}.full_mm") > 0:
                    raise ValueError(f"{where}.full_mm must be > 0")
                drives.append(Drive(ch, shape, scale, int(sign),
                                    None if full is None else float(full), unless))
    return OutputMapping(kind, tuple(drives), source)


def load_mapping(kind: str, path: str | Path | None = None) -> OutputMapping:
    """The FAP or ARKit mapping of ``path``, or the one shipped with the program."""
    path = Path(path) if path is not None else (
        FAP_MAPPING_FILE if kind == "fap" else ARKIT_MAPPING_FILE)
    data = read_json_file(path, f"{kind} mapping")
    try:
        return mapping_from_json(data, kind, str(path))
    except ValueError as exc:
        raise FormatError(f"not a valid {kind} mapping: {exc}", path) from None


def _unexpressed(anim: Animation, mapping: OutputMapping, what: str) -> list[str]:
    lost = [c for c in anim.channels if c not in mapping.channels()]
    if not lost:
        return []
    return [f"the {what} cannot express channel(s) {', '.join(lost)} (no entry in "
            f"{mapping.source}); they are not written"]


# -- MPEG-4 FAP ------------------------------------------------------------------------------

def fap_values(
    anim: Animation, mapping: OutputMapping, mns0_mm: float = DEFAULT_MNS0_MM,
    mw0_mm: float = DEFAULT_MW0_MM,
) -> tuple[list[int], np.ndarray]:
    """(the FAP numbers written, ascending; their integer values, frames x FAPs).

    value = round(sum of scale x channel (mm) / (MNS0 / 1024)), MW0 for FAPs 6, 7, 53, 54."""
    for name, v in (("MNS0", mns0_mm), ("MW0", mw0_mm)):
        if not (np.isfinite(v) and v > 0):
            raise UserError(f"{name} must be a positive length in mm, not {v}")
    drives = mapping.active(list(anim.channels))
    faps = sorted({int(d.target) for d in drives})
    mm = np.zeros((anim.times.size, len(faps)))
    col = {f: i for i, f in enumerate(faps)}
    for d in drives:
        mm[:, col[int(d.target)]] += d.scale * anim.face(d.channel)
    unit = np.array([(mw0_mm if f in HORIZONTAL_FAPS else mns0_mm) / 1024.0 for f in faps])
    return faps, np.rint(mm / unit).astype(np.int64)


def fap_text(
    anim: Animation, mapping: OutputMapping, mns0_mm: float = DEFAULT_MNS0_MM,
    mw0_mm: float = DEFAULT_MW0_MM,
) -> str:
    """The FAP file: ``2.1 NAME FPS NFRAMES``, then per frame the mask line (68 flags) and
    ``FRAME VALUE...`` of the masked FAPs in ascending order."""
    faps, vals = fap_values(anim, mapping, mns0_mm, mw0_mm)
    mask = np.zeros(N_FAPS, dtype=int)
    mask[np.asarray(faps, dtype=int) - 1] = 1
    mask_line = " ".join(map(str, mask))
    n = anim.times.size
    name = "_".join(anim.name.split()) or "coartic"
    header = f"2.1 {name} {anim.fps:g} {n}\n"
    cells: list[Cell] = [Const(mask_line + "\n"), Int(np.arange(n))]
    for i in range(len(faps)):
        cells += [Const(" "), Int(vals[:, i])]
    return header + table_text(cells + [Const("\n")], n)


# -- Live Link Face (ARKit) ------------------------------------------------------------------

def preset_extreme(preset: Preset, channel: str, sign: int) -> float:
    """The preset's largest ``sign x (T - T_rest)`` on ``channel`` over its phonemes (0 if
    none): the farthest its targets take the face from the rest class's target."""
    rest = preset.get(preset.name_of(REST), channel, "T")
    vals = [sign * (preset.get(ph, channel, "T") - rest) for ph in preset.phonemes
            if channel in preset.phonemes[ph]]
    return max([0.0, *vals])


def arkit_weights(anim: Animation, mapping: OutputMapping) -> tuple[np.ndarray, list[str]]:
    """(weights 0..1, frames x 52 in Apple's order; warnings). A shape's weight is the sum
    of ``scale x sign x channel / full_mm`` over its entries, clipped to 0..1; ``full_mm``
    defaults to the preset's extreme of ``sign x T`` on the channel (rest -> 0)."""
    w = np.zeros((anim.times.size, len(ARKIT_SHAPES)))
    index = {s: i for i, s in enumerate(ARKIT_SHAPES)}
    warnings = []
    for d in mapping.active(list(anim.channels)):
        full = d.full_mm if d.full_mm is not None else preset_extreme(anim.preset, d.channel,
                                                                      d.sign)
        if not full > 0:
            warnings.append(f"{d.target}: the preset has no target with "
                            f"{'+' if d.sign > 0 else '-'}{d.channel}; the shape stays 0")
            continue
        w[:, index[d.target]] += d.scale * d.sign * anim.face(d.channel) / full
    return np.clip(w, 0.0, 1.0), warnings


def timecodes(times: np.ndarray, fps: float) -> list[np.ndarray]:
    """(HH, MM, SS, FF, mmm) of each instant: FF the frame within the second at ``fps``,
    mmm the thousandths of a frame (0 on our frames)."""
    frames = np.asarray(times, dtype=float) * fps
    whole = np.floor(frames + 1e-6)
    sub = np.clip(np.rint((frames - whole) * 1000), 0, 999).astype(np.int64)
    fps_i = int(np.ceil(fps - 1e-9))
    secs = np.floor(whole / fps + 1e-9).astype(np.int64)
    ff = np.clip(np.rint(whole - secs * fps), 0, fps_i - 1).astype(np.int64)
    return [secs // 3600, secs // 60 % 60, secs % 60, ff, sub]


def livelink_text(anim: Animation, mapping: OutputMapping) -> tuple[str, list[str]]:
    """Live Link Face CSV: ``Timecode,BlendShapeCount,`` 52 shapes, 9 rotations; one row per
    frame; undriven shapes and the rotations written as 0."""
    w, warnings = arkit_weights(anim, mapping)
    driven = sorted({ARKIT_SHAPES.index(d.target) for d in mapping.active(list(anim.channels))})
    hh, mm, ss, ff, sub = timecodes(anim.times - anim.times[0], anim.fps)
    cells: list[Cell] = [Int(hh, 2), Const(":"), Int(mm, 2), Const(":"), Int(ss, 2),
                         Const(":"), Int(ff, 2), Const("."), Int(sub, 3),
                         Const(f",{len(ARKIT_SHAPES) + len(LIVELINK_ROTATIONS)}")]
    for i in range(len(ARKIT_SHAPES)):
        cells += [Const(","), Fixed(w[:, i], 6)] if i in driven else [Const(",0")]
    cells += [Const(",0" * len(LIVELINK_ROTATIONS) + "\n")]
    header = ",".join(LIVELINK_HEADER) + "\n"
    return header + table_text(cells, anim.times.size), warnings


# -- one call per export -----------------------------------------------------------------------

@dataclass(frozen=True)
class ExportSettings:
    """What an export needs besides the trajectories; defaults documented in docs/formats.md."""

    mns0_mm: float = DEFAULT_MNS0_MM
    mw0_mm: float = DEFAULT_MW0_MM
    mapping: str | Path | None = None  # FAP or ARKit mapping file; None = the shipped one


def render(anim: Animation, fmt: str,
           settings: ExportSettings | None = None) -> tuple[str, list[str]]:
    """(the text of ``anim`` in ``fmt`` = csv | fap | livelink, warnings)."""
    settings = settings or ExportSettings()
    if fmt == "csv":
        return csv_text(anim), []
    if fmt == "fap":
        mapping = load_mapping("fap", settings.mapping)
        return (fap_text(anim, mapping, settings.mns0_mm, settings.mw0_mm),
                _unexpressed(anim, mapping, "FAP file"))
    if fmt == "livelink":
        mapping = load_mapping("arkit", settings.mapping)
        text, warnings = livelink_text(anim, mapping)
        return text, _unexpressed(anim, mapping, "Live Link CSV") + warnings
    raise UserError(f"unknown format {fmt!r} (known: {', '.join(FORMATS)})")


def export(
    path: str | Path, preset: Preset, phones: Sequence[Segment], fmt: str = "csv",
    fps: float = 100.0, channels: Sequence[str] | None = None,
    settings: ExportSettings | None = None,
    rest: Mapping[str, float] | None = None, speech_rate: float | None = None,
) -> list[str]:
    """Sample, render and write atomically; returns the warnings (channels not expressed)."""
    anim = animate(preset, phones, fps, channels, name=Path(path).stem, rest=rest,
                   speech_rate=speech_rate)
    text, warnings = render(anim, fmt, settings)
    write_atomic(path, text.encode("utf-8"))
    return warnings
