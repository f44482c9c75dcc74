"""Presets: the model's values per phoneme and channel, as JSON (SPEC section 4).

A preset is plain data. ``Preset.segment_params`` turns it into the per-segment parameter
arrays that :mod:`core.model` evaluates, applying the label map and the speech rate.
"""

from __future__ import annotations

import math
from collections.abc import Iterable, Mapping, Sequence
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import numpy as np

from . import model
from .errors import FormatError
from .files import brief
from .jsonio import read_json_file, write_json_atomic
from .labels import LabelMap
from .params import CHANNELS, DEFAULT_VARIANT, DEFAULTS, PARAM_NAMES, VARIANTS

FORMAT = "coartic-preset"
VERSION = 1

#: SPEC ranges that a preset's values must respect (None = unbounded on that side);
#: open ends are checked as open.
_VALID: dict[str, tuple[float | None, float | None, bool, bool]] = {
    # name: (lower, upper, lower_open, upper_open)
    "a": (0.0, 1.0, True, False),
    "q_bw": (0.0, None, True, False),
    "q_fw": (0.0, None, True, False),
    "c_bw": (0.0, None, True, False),
    "c_fw": (0.0, None, True, False),
    "k_R": (0.0, 1.0, False, False),
    "b_bw": (-1.0, 1.0, False, False),
    "b_fw": (-1.0, 1.0, False, False),
    "p_bw": (0.0, None, True, False),
    "p_fw": (0.0, None, True, False),
}


#: magnitudes beyond which a value is a damaged file, not a choice (the SPEC leaves T, dt and
#: the rates open-ended; these keep the model's arithmetic finite)
_MAGNITUDE: dict[str, float] = {
    "T": 1e4, "dt": 60.0, "T_rate": 1e4, "q_bw": 1e8, "q_fw": 1e8, "c_bw": 50.0, "c_fw": 50.0,
    "p_bw": 100.0, "p_fw": 100.0,
}


def check_value(name: str, value: Any, where: str = "") -> float:
    """A parameter value as float, or ValueError saying what is wrong with it."""
    if name not in DEFAULTS:
        raise ValueError(f"{where}unknown parameter {brief(name)} "
                         f"(known: {', '.join(PARAM_NAMES)})")
    if isinstance(value, bool) or not isinstance(value, (int, float)):
        raise ValueError(f"{where}{name} must be a number, not {brief(value)}")
    v = float(value)
    if not math.isfinite(v):
        raise ValueError(f"{where}{name} must be finite, not {value!r}")
    cap = _MAGNITUDE.get(name)
    if cap is not None and abs(v) > cap:
        raise ValueError(f"{where}{name} = {v:g} is absurdly large (|{name}| must be at most "
                         f"{cap:g})")
    lo, hi, lo_open, hi_open = _VALID.get(name, (None, None, False, False))
    if lo is not None and (v < lo or (lo_open and v == lo)):
        raise ValueError(f"{where}{name} = {v} is out of range (must be {'>' if lo_open else '>='}"
                         f" {lo})")
    if hi is not None and (v > hi or (hi_open and v == hi)):
        raise ValueError(f"{where}{name} = {v} is out of range (must be <= {hi})")
    return v


@dataclass
class Preset:
    """Values per phoneme per channel; parameters not given take the SPEC defaults."""

    phonemes: dict[str, dict[str, dict[str, float]]] = field(default_factory=dict)
    channels: dict[str, dict[str, str]] = field(default_factory=dict)
    label_map: LabelMap = field(default_factory=LabelMap)
    variant: str = DEFAULT_VARIANT
    #: reference speech rate (phones/s) at which T applies as given; T_rate scales from it
    rate_ref: float | None = None
    provenance: dict[str, Any] = field(default_factory=dict)

    # -- values ------------------------------------------------------------------------
    def params(self, phoneme: str, channel: str) -> dict[str, float]:
        """All parameters of one phoneme on one channel, defaults filled in."""
        out = dict(DEFAULTS)
        out.update(self.phonemes.get(phoneme, {}).get(channel, {}))
        return out

    def get(self, phoneme: str, channel: str, name: str) -> float:
        return float(self.phonemes.get(phoneme, {}).get(channel, {}).get(name, DEFAULTS[name]))

    def set(self, phoneme: str, channel: str, name: str, value: float) -> None:
        v = check_value(name, value)
        self.phonemes.setdefault(phoneme, {}).setdefault(channel, {})[name] = v
        self.channels.setdefault(channel, {"unit": "mm"})

    def copy(self) -> Preset:
        return Preset.from_json(self.to_json())

    def phoneme_names(self) -> list[str]:
        return sorted(self.phonemes)

    def missing(self, labels: Iterable[str]) -> list[str]:
        """Model phonemes of ``labels`` (after the label map) that the preset has no entry for."""
        return sorted({self.label_map(lab) for lab in labels} - set(self.phonemes))

    def segment_params(
        self, labels: Sequence[str], channel: str, speech_rate: float | None = None,
        xp: Any = np,
    ) -> dict[str, Any]:
        """Per-segment parameter arrays (n,) for the model, from raw segment labels.

        The speech rate (phones/s) changes each target by ``T_rate * (rate - rate_ref)``.
        """
        rows = {}  # one lookup per distinct label
        for lab in labels:
            if lab not in rows:
                vals = self.params(self.label_map(lab), channel)
                rows[lab] = [vals[name] for name in PARAM_NAMES]
        table = np.asarray([rows[lab] for lab in labels], dtype=float).reshape(-1, len(PARAM_NAMES))
        arrays = {name: table[:, i].copy() for i, name in enumerate(PARAM_NAMES)}
        if speech_rate is not None and self.rate_ref is not None:
            arrays["T"] = model.rate_adjusted_targets(arrays["T"], arrays["T_rate"],
                                                      speech_rate - self.rate_ref)
        return {k: xp.asarray(v) for k, v in arrays.items()}

    # -- JSON --------------------------------------------------------------------------
    def to_json(self) -> dict[str, Any]:
        model: dict[str, Any] = {"variant": self.variant}
        if self.rate_ref is not None:
            model["rate_ref"] = self.rate_ref
        chans = {c: dict(self.channels.get(c, {"unit": "mm"})) for c in self.channel_names()}
        return {
            "format": FORMAT,
            "version": VERSION,
            "model": model,
            "channels": chans,
            "label_map": self.label_map.to_json(),
            "phonemes": {
                ph: {ch: {k: float(v) for k, v in vals.items()} for ch, vals in chs.items()}
                for ph, chs in sorted(self.phonemes.items())
            },
            "provenance": dict(self.provenance),
        }

    def channel_names(self) -> list[str]:
        names = set(self.channels)
        for chs in self.phonemes.values():
            names.update(chs)
        order = list(CHANNELS)
        return sorted(names, key=lambda c: (order.index(c) if c in order else len(order), c))

    @classmethod
    def from_json(cls, data: Any, source: str = "preset") -> Preset:
        """Validate and read a preset object; ValueError names the field that is wrong."""
        if not isinstance(data, Mapping):
            raise ValueError("the preset must be a JSON object")
        if data.get("format", FORMAT) != FORMAT:
            raise ValueError(f"format is {brief(data.get('format'))}, expected {FORMAT!r}")
        version = data.get("version", VERSION)
        if not isinstance(version, int) or version > VERSION or version < 1:
            raise ValueError(f"version {brief(version)} is not supported (this program "
                             "reads 1)")
        model = data.get("model", {}) or {}
        if not isinstance(model, Mapping):
            raise ValueError("model must be an object")
        variant = model.get("variant", DEFAULT_VARIANT)
        if variant not in VARIANTS:
            raise ValueError(f"model.variant is {brief(variant)}, expected one of "
                             f"{list(VARIANTS)}")
        rate_ref = model.get("rate_ref")
        if rate_ref is not None and (
            isinstance(rate_ref, bool) or not isinstance(rate_ref, (int, float))
            or not 0 < rate_ref <= 1e3
        ):
            raise ValueError("model.rate_ref must be a positive number up to 1000, not "
                             f"{brief(rate_ref)}")
        channels = data.get("channels", {}) or {}
        if not isinstance(channels, Mapping) or not all(
            isinstance(v, Mapping) for v in channels.values()
        ):
            raise ValueError("channels must map channel names to objects like {\"unit\": \"mm\"}")
        try:
            label_map = LabelMap.from_json(data.get("label_map"))
        except ValueError as exc:
            raise ValueError(f"label_map: {exc}") from None
        phonemes_in = data.get("phonemes", {}) or {}
        if not isinstance(phonemes_in, Mapping):
            raise ValueError("phonemes must be an object {label: {channel: {param: value}}}")
        phonemes: dict[str, dict[str, dict[str, float]]] = {}
        for ph, chs in phonemes_in.items():
            if not isinstance(chs, Mapping):
                raise ValueError(f"phonemes.{ph} must be an object {{channel: {{...}}}}")
            phonemes[ph] = {}
            for ch, vals in chs.items():
                if not isinstance(vals, Mapping):
                    raise ValueError(f"phonemes.{ph}.{ch} must be an object {{param: value}}")
                phonemes[ph][ch] = {
                    k: check_value(k, v, f"phonemes.{ph}.{ch}.") for k, v in vals.items()
                }
        prov = data.get("provenance", {}) or {}
        if not isinstance(prov, Mapping):
            raise ValueError("provenance must be an object")
        return cls(
            phonemes=phonemes,
            channels={k: dict(v) for k, v in channels.items()},
            label_map=label_map,
            variant=variant,
            rate_ref=None if rate_ref is None else float(rate_ref),
            provenance=dict(prov),
        )

    @classmethod
    def load(cls, path: str | Path) -> Preset:
        """Read a preset file; FormatError names the file and the problem."""
        data = read_json_file(path, "preset")
        try:
            return cls.from_json(data)
        except ValueError as exc:
            raise FormatError(f"not a valid preset: {exc}", path) from None

    def save(self, path: str | Path) -> None:
        """Write the preset atomically; its folder must exist (UserError otherwise)."""
        write_json_atomic(path, self.to_json(), make_folders=False)
