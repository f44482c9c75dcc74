"""Channel mappings: which sensor axis gives each articulatory channel (SPEC section 2).

A mapping is plain data, stored in sessions and editable by the user. Each channel is one
sensor axis, optionally minus another sensor axis (a difference channel such as lip opening,
or a position relative to a reference sensor), times a sign and a scale::

    {"format": "coartic-mapping", "version": 1, "name": "hprc",
     "aliases": {},
     "channels": {
        "LO":  {"sensor": "UL", "axis": "z", "minus": {"sensor": "LL", "axis": "z"}},
        "ULP": {"sensor": "UL", "axis": "x"},
        "JO":  {"sensor": "JAW", "axis": "z", "sign": -1}}}

``sign`` is +1 (default) or -1; ``scale`` (default 1) multiplies the result (for instance 2 for
a lip width estimated from one mouth-corner sensor). ``aliases`` names raw sensors
(``{"UL": "CH6"}``) for sources whose sensors have no names of their own (Carstens channels).
A sensor or axis the recording does not have gives no channel and a warning, never an error.
"""

from __future__ import annotations

import json
import math
from collections.abc import Mapping
from dataclasses import dataclass, field
from typing import Any

import numpy as np

from .jsonio import JsonValueError, parse_json
from .params import CHANNELS

MAPPING_FORMAT = "coartic-mapping"
MAPPING_VERSION = 1


@dataclass(frozen=True)
class AxisRef:
    """One coordinate of one sensor, e.g. ``AxisRef("LL", "z")``."""

    sensor: str
    axis: str

    def to_json(self) -> dict[str, str]:
        return {"sensor": self.sensor, "axis": self.axis}

    def __str__(self) -> str:
        return f"{self.sensor}.{self.axis}"


@dataclass(frozen=True)
class ChannelSpec:
    """``sign * scale * (sensor.axis - minus.sensor.minus.axis)``; ``minus`` is optional."""

    sensor: str
    axis: str
    sign: int = 1
    scale: float = 1.0
    minus: AxisRef | None = None

    def to_json(self) -> dict[str, Any]:
        out: dict[str, Any] = {"sensor": self.sensor, "axis": self.axis}
        if self.sign != 1:
            out["sign"] = self.sign
        if self.scale != 1.0:
            out["scale"] = self.scale
        if self.minus is not None:
            out["minus"] = self.minus.to_json()
        return out

    @classmethod
    def from_json(cls, data: Any, where: str = "channel") -> ChannelSpec:
        if not isinstance(data, Mapping):
            raise ValueError(f"{where} must be an object with 'sensor' and 'axis'")
        unknown = set(data) - {"sensor", "axis", "sign", "scale", "minus"}
        if unknown:
            raise ValueError(f"{where}: unknown field(s) {', '.join(sorted(unknown))}")
        sensor, axis = data.get("sensor"), data.get("axis", "v")
        if not isinstance(sensor, str) or not sensor:
            raise ValueError(f"{where}.sensor must be a sensor name")
        if not isinstance(axis, str) or not axis:
            raise ValueError(f"{where}.axis must be an axis name such as 'x'")
        sign = data.get("sign", 1)
        if isinstance(sign, bool) or sign not in (1, -1):
            raise ValueError(f"{where}.sign must be 1 or -1")
        scale = data.get("scale", 1.0)
        if (isinstance(scale, bool) or not isinstance(scale, int | float)
                or not math.isfinite(scale) or scale == 0):
            raise ValueError(f"{where}.scale must be a finite non-zero number")
        minus = data.get("minus")
        ref = None
        if minus is not None:
            if not isinstance(minus, Mapping) or not isinstance(minus.get("sensor"), str):
                raise ValueError(f"{where}.minus must be an object with 'sensor' and 'axis'")
            if set(minus) - {"sensor", "axis"}:
                raise ValueError(f"{where}.minus takes only 'sensor' and 'axis'")
            m_axis = minus.get("axis", "v")
            if not isinstance(m_axis, str) or not m_axis:
                raise ValueError(f"{where}.minus.axis must be an axis name")
            ref = AxisRef(minus["sensor"], m_axis)
        return cls(sensor=sensor, axis=axis, sign=int(sign), scale=float(scale), minus=ref)

    def describe(self) -> str:
        """A short formula, e.g. ``UL.z - LL.z`` or ``-JAW.z``."""
        body = f"{self.sensor}.{self.axis}"
        if self.minus is not None:
            body = f"{body} - {self.minus}"
            if self.sign == -1 or self.scale != 1.0:
                body = f"({body})"
        if self.scale != 1.0:
            body = f"{self.scale:g}*{body}"
        return f"-{body}" if self.sign == -1 else body


@dataclass
class ChannelMapping:
    """Per-source rules from sensors to the model's channels; see the module docstring."""

    name: str = "custom"
    channels: dict[str, ChannelSpec] = field(default_factory=dict)
    aliases: dict[str, str] = field(default_factory=dict)
    description: str = ""

    def __post_init__(self) -> None:
        bad = [c for c in self.channels if c not in CHANNELS]
        if bad:
            raise ValueError(f"mapping '{self.name}': unknown channel(s) {', '.join(bad)} "
                             f"(channels are {', '.join(CHANNELS)})")
        # keep the SPEC's channel order
        self.channels = {c: self.channels[c] for c in CHANNELS if c in self.channels}

    # -- serialisation --------------------------------------------------------------------
    def to_json(self) -> dict[str, Any]:
        out: dict[str, Any] = {"format": MAPPING_FORMAT, "version": MAPPING_VERSION,
                               "name": self.name}
        if self.description:
            out["description"] = self.description
        if self.aliases:
            out["aliases"] = dict(self.aliases)
        out["channels"] = {c: s.to_json() for c, s in self.channels.items()}
        return out

    @classmethod
    def from_json(cls, data: Any) -> ChannelMapping:
        """Read the JSON form (an object, or a string holding one).

        Also accepts the bare form ``{channel: {...}, ...}``. Raises ValueError naming the
        offending field.
        """
        if isinstance(data, ChannelMapping):
            return data
        if isinstance(data, str | bytes):
            try:
                data = parse_json(data)
            except json.JSONDecodeError as exc:
                raise ValueError(f"mapping is not valid JSON ({exc.msg})") from None
            except UnicodeDecodeError:
                raise ValueError("mapping is not UTF-8 text") from None
            except JsonValueError as exc:
                raise ValueError(f"mapping refused: {exc}") from None
        if not isinstance(data, Mapping):
            raise ValueError("mapping must be an object")
        if "channels" not in data:
            data = {"channels": data}
        fmt = data.get("format", MAPPING_FORMAT)
        if fmt != MAPPING_FORMAT:
            raise ValueError(f"mapping format is {fmt!r}, expected {MAPPING_FORMAT!r}")
        version = data.get("version", MAPPING_VERSION)
        if not isinstance(version, int) or version > MAPPING_VERSION:
            raise ValueError(f"mapping version {version!r} is newer than this program reads")
        chans = data["channels"]
        if not isinstance(chans, Mapping):
            raise ValueError("mapping.channels must be an object")
        specs = {}
        for ch, spec in chans.items():
            if ch not in CHANNELS:
                raise ValueError(f"mapping.channels: unknown channel {ch!r} "
                                 f"(channels are {', '.join(CHANNELS)})")
            specs[ch] = ChannelSpec.from_json(spec, f"mapping.channels.{ch}")
        aliases = data.get("aliases") or {}
        if not isinstance(aliases, Mapping) or not all(
                isinstance(k, str) and isinstance(v, str) for k, v in aliases.items()):
            raise ValueError("mapping.aliases must map names to sensor names")
        name = data.get("name", "custom")
        if not isinstance(name, str):
            raise ValueError("mapping.name must be a string")
        desc = data.get("description", "")
        return cls(name=name, channels=specs, aliases=dict(aliases),
                   description=str(desc) if desc else "")

    # -- editing --------------------------------------------------------------------------
    def with_channel(self, channel: str, spec: ChannelSpec | Mapping | None) -> ChannelMapping:
        """A copy with ``channel`` set to ``spec`` (None removes it); renamed to 'custom'
        unless already custom-named."""
        chans = dict(self.channels)
        if spec is None:
            chans.pop(channel, None)
        else:
            chans[channel] = (spec if isinstance(spec, ChannelSpec)
                              else ChannelSpec.from_json(spec, f"mapping.channels.{channel}"))
        return ChannelMapping(name=self.name, channels=chans, aliases=dict(self.aliases),
                              description=self.description)

    def sensor_name(self, name: str) -> str:
        """The raw sensor an alias stands for (the name itself if it is no alias)."""
        return self.aliases.get(name, name)

    def describe(self, channel: str) -> str:
        spec = self.channels.get(channel)
        return "" if spec is None else spec.describe()

    # -- evaluation -----------------------------------------------------------------------
    def apply(
        self, sensors: Mapping[str, np.ndarray], axes: Mapping[str, tuple[str, ...]]
    ) -> tuple[dict[str, np.ndarray], list[str]]:
        """Compute the channels from sensor arrays ``(N, k)`` with axis names ``axes[name]``.

        Returns ``(channels, warnings)``; a channel whose sensor or axis is missing, or whose
        values are all missing, is left out with a warning naming it.
        """
        out: dict[str, np.ndarray] = {}
        warnings: list[str] = []

        def column(ref: AxisRef, ch: str) -> np.ndarray | None:
            raw = self.sensor_name(ref.sensor)
            shown = ref.sensor if raw == ref.sensor else f"{ref.sensor} ({raw})"
            if raw not in sensors:
                warnings.append(f"{ch}: no sensor {shown} in this recording "
                                f"(mapping '{self.name}'); {ch} left out")
                return None
            names = tuple(axes.get(raw, ("x", "y", "z")[: np.shape(sensors[raw])[1]]))
            if ref.axis not in names:
                warnings.append(f"{ch}: sensor {shown} has no axis {ref.axis!r} "
                                f"(it has {', '.join(names)}); {ch} left out")
                return None
            return np.asarray(sensors[raw], dtype=np.float64)[:, names.index(ref.axis)]

        for ch, spec in self.channels.items():
            a = column(AxisRef(spec.sensor, spec.axis), ch)
            if a is None:
                continue
            if spec.minus is not None:
                b = column(spec.minus, ch)
                if b is None:
                    continue
                a = a - b
            values = spec.sign * spec.scale * a
            if not np.isfinite(values).any():
                warnings.append(f"{ch}: {spec.describe()} has no valid samples; {ch} left out")
                continue
            values = np.where(np.isfinite(values), values, np.nan)
            out[ch] = values.astype(np.float64, copy=False)
        return out, warnings


def _spec(sensor: str, axis: str, sign: int = 1, minus: tuple[str, str] | None = None,
          scale: float = 1.0) -> ChannelSpec:
    return ChannelSpec(sensor, axis, sign, scale, None if minus is None else AxisRef(*minus))


def _lips(up: str, lo: str, jaw: str | None, vert: str, front: str, front_sign: int
          ) -> dict[str, ChannelSpec]:
    """The lip channels shared by every EMA layout: opening, heights, protrusions, jaw."""
    out = {
        "LO": _spec(up, vert, 1, (lo, vert)),
        "ULO": _spec(up, vert),
        "LLO": _spec(lo, vert),
        "ULP": _spec(up, front, front_sign),
        "LLP": _spec(lo, front, front_sign),
    }
    if jaw is not None:
        out["JO"] = _spec(jaw, vert, -1)
    return out


def _builtin() -> dict[str, ChannelMapping]:
    hprc = ChannelMapping(
        name="hprc",
        description="Haskins/MVIEW head-corrected EMA: x anterior, y lateral, z up, origin at "
        "the upper incisor. LW is twice ML.y (one mouth-corner sensor, symmetric mouth "
        "assumed); JO is -JAW.z.",
        channels={**_lips("UL", "LL", "JAW", "z", "x", 1), "LW": _spec("ML", "y", 1, scale=2.0)},
    )
    emu = ChannelMapping(
        name="emu",
        description="EMU 'ema' demo database (IPS Munich): x lateral, y towards the back, "
        "z up; protrusion is -y; JO is -JW.z.",
        channels=_lips("UL", "LL", "JW", "z", "y", -1),
    )
    mocha = ChannelMapping(
        name="mocha",
        description="MOCHA-TIMIT (EST channel set): midsagittal x (negative towards the "
        "front) and y (up), relative to the upper incisor; protrusion is -x; JO is -LI.y "
        "(lower incisor).",
        channels=_lips("UL", "LL", "LI", "y", "x", -1),
    )
    ag501 = ChannelMapping(
        name="ag501",
        description="Carstens AG501 sweeps of the R package ag501: channels 1-2 reference, "
        "3 TB, 4 TD, 5 TT, 6 UL, 7 LL, 8 jaw (inferred: undocumented, moves with the lower "
        "lip); head-normalised, x anterior, y lateral, z up; JO is -JAW.z.",
        aliases={"REF1": "CH1", "REF2": "CH2", "TB": "CH3", "TD": "CH4", "TT": "CH5",
                 "UL": "CH6", "LL": "CH7", "JAW": "CH8"},
        channels=_lips("UL", "LL", "JAW", "z", "x", 1),
    )
    generic = ChannelMapping(
        name="generic",
        description="Markers or sensors named UL, LL, LC/RC (left/right mouth corner), JAW in "
        "a frame with x anterior, y towards the speaker's left, z up (edit to match your "
        "lab's axes); LW is LC.y - RC.y.",
        channels={**_lips("UL", "LL", "JAW", "z", "x", 1),
                  "LW": _spec("LC", "y", 1, ("RC", "y"))},
    )
    identity = ChannelMapping(
        name="csv",
        description="Columns named after the channels (LO, ULO, ..., optionally with a unit "
        "suffix such as LO_mm) are the channels.",
        channels={c: _spec(c, "v") for c in CHANNELS},
    )
    out = {"hprc": hprc, "emu": emu, "mocha": mocha, "ag501": ag501, "generic": generic,
           "csv": identity}
    # aliases by loader name
    out["mview"] = hprc
    out["est"] = mocha
    out["mocha-ascii"] = mocha
    out["ag50x"] = ag501
    out["c3d"] = generic
    return out


#: Built-in mappings by source or loader name. Treat as read-only (copy via to_json/from_json).
BUILTIN_MAPPINGS: dict[str, ChannelMapping] = _builtin()


def resolve_mapping(mapping: ChannelMapping | Mapping | str | None, default: str
                    ) -> ChannelMapping:
    """A :class:`ChannelMapping` from an object, its JSON form, a built-in name or None
    (the built-in mapping ``default``). Raises ValueError for anything else."""
    if mapping is None:
        mapping = default
    if isinstance(mapping, ChannelMapping):
        return mapping
    if isinstance(mapping, str):
        key = mapping.strip()
        if key in BUILTIN_MAPPINGS:
            return ChannelMapping.from_json(BUILTIN_MAPPINGS[key].to_json())
        if key.startswith("{"):
            return ChannelMapping.from_json(key)
        raise ValueError(f"unknown mapping {mapping!r} (built-in: "
                         f"{', '.join(sorted(BUILTIN_MAPPINGS))})")
    return ChannelMapping.from_json(mapping)
