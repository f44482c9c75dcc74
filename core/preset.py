"""Presets: the model's values per phoneme and channel, as JSON (SPEC section 4).

A preset is plain data. ``Preset.segment_params`` turns it into the per-segment parameter
arrays that :mod:`core.model` evaluates, applying the label map and the speech rate.

A preset may carry a speaker profile: per channel an offset (mm) and a gain that map the
model's trajectory F onto one speaker's movement, ``offset + gain * F`` (still a displacement
from the recording's rest). :func:`core.synthesis.trajectory` applies it; absent = identity.
It may also carry named profiles, one per speaker a fit saw (``speakers``), each with the
speaker's rest value per channel; :meth:`Preset.for_speaker` makes one of them the profile
applied.
A label finds its entry by :meth:`Preset.name_of`, the one lookup of every front end. Keys
and labels are read by the same label map, so a preset keyed by the Italian SAMPA ``a``,
``p``, ... serves labels ``a``, ``p``, ... and ``AA``, ``P``, ... alike.
A phoneme the preset has no entry for (on a channel) takes the values of its nearest class
(:mod:`core.phonemes`) that has at least one member in the preset on that channel: the mean
of the members' values, geometric for log-scale parameters (``q_bw``, ``q_fw``). A phoneme
with no such class (or outside the inventory) takes the SPEC defaults.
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
from .params import CHANNELS, DEFAULT_VARIANT, DEFAULTS, PARAM_NAMES, PARAM_SPECS, VARIANTS
from .phonemes import class_chain, class_members, describe
from .recording import MAX_SPEECH_RATE
from .values import check_value

FORMAT = "coartic-preset"
VERSION = 1

#: a speaker profile's gain must lie strictly inside (1 / SPEAKER_GAIN_LIMIT, SPEAKER_GAIN_LIMIT)
SPEAKER_GAIN_LIMIT = 100.0


@dataclass(frozen=True)
class SpeakerChannel:
    """One channel of a speaker profile: the model's displacement F becomes
    ``offset_mm + gain * F`` (mm); ``rest_mm``: the speaker's rest value, which the
    displacement is from (None = each recording's own)."""

    offset_mm: float = 0.0
    gain: float = 1.0
    rest_mm: float | None = None

    def apply(self, f: np.ndarray) -> np.ndarray:
        """``offset_mm + gain * f``; the identity profile returns ``f`` itself."""
        if self.offset_mm == 0.0 and self.gain == 1.0:
            return f
        return self.offset_mm + self.gain * f

    def then(self, offset_mm: float, gain: float) -> SpeakerChannel:
        """The profile that applies this one and then ``offset_mm + gain * (...)``."""
        return SpeakerChannel(offset_mm + gain * self.offset_mm, gain * self.gain,
                              self.rest_mm)

    def to_json(self) -> dict[str, float]:
        out = {"offset_mm": float(self.offset_mm), "gain": float(self.gain)}
        if self.rest_mm is not None:
            out["rest_mm"] = float(self.rest_mm)
        return out

    @classmethod
    def from_json(cls, data: Any, where: str = "speaker.") -> SpeakerChannel:
        """Validate one channel's profile; ValueError names the field that is wrong."""
        if not isinstance(data, Mapping):
            raise ValueError(f"{where.rstrip('.')} must be an object {{\"offset_mm\", \"gain\"}}")
        unknown = sorted(set(data) - {"offset_mm", "gain", "rest_mm"})
        if unknown:
            raise ValueError(f"{where}{unknown[0]} is not a speaker field (offset_mm, gain, "
                             "rest_mm)")
        vals: dict[str, Any] = {}
        for name, default in (("offset_mm", 0.0), ("gain", 1.0), ("rest_mm", None)):
            v = data.get(name, default)
            if v is None and default is None:
                vals[name] = None
                continue
            if isinstance(v, bool) or not isinstance(v, (int, float)) or not math.isfinite(v):
                raise ValueError(f"{where}{name} must be a finite number, not {v!r}")
            vals[name] = float(v)
        g = vals["gain"]
        lim = SPEAKER_GAIN_LIMIT
        if not 1.0 / lim < g < lim:
            raise ValueError(f"{where}gain = {g} is out of range (must be between "
                             f"{1.0 / lim} and {lim})")
        return cls(vals["offset_mm"], g, vals["rest_mm"])


IDENTITY = SpeakerChannel()

#: a speaker profile: per channel its offset, gain and rest
Profile = dict[str, SpeakerChannel]
@dataclass(frozen=True)
class Resolution:
    """Where a label's values come from: ``source`` is ``entry`` (the phoneme's own),
    ``class`` (the mean over ``members``, the phonemes of class ``class_key`` that the preset
    has) or ``default`` (the SPEC defaults)."""

    label: str
    phoneme: str
    source: str
    class_key: str | None = None
    members: tuple[str, ...] = ()

    def describe(self) -> str:
        """One line for reports: ``m -> M (bilabial nasal)``, ``ZH -> class postalveolar
        fricative (from SH)``, ``XX -> defaults``."""
        head = self.label if self.label == self.phoneme else f"{self.label} -> {self.phoneme}"
        if self.source == "entry":
            kind = describe(self.phoneme)
            if self.label == self.phoneme:
                return f"{self.phoneme} ({kind})" if kind else self.phoneme
            return f"{head} ({kind})" if kind else head
        if self.source == "class":
            return f"{head} -> class {self.class_key} (from {', '.join(self.members)})"
        return f"{head} -> defaults"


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
    #: speaker profile per channel (offset, gain on F); a channel not named is the identity
    speaker: dict[str, SpeakerChannel] = field(default_factory=dict)
    #: named speaker profiles (the speakers a fit saw); :meth:`for_speaker` applies one
    speakers: dict[str, Profile] = field(default_factory=dict)
    _index: tuple[Any, dict[str, str], dict[str, str]] | None = field(
        default=None, init=False, repr=False, compare=False)

    # -- names -------------------------------------------------------------------------
    def name_of(self, label: str) -> str:
        """The name under which this preset holds a raw label's values: the label's group
        (label map), the label itself if it is a key, its model phoneme if that is a key, the
        key whose model phoneme it is, else its model phoneme (which then takes a class's
        values or the defaults). ``synth``, ``evaluate``, ``fit`` and the window all ask this."""
        raw = label.strip()
        if raw in self.phonemes and raw not in self.label_map.groups:
            return raw
        ph = self.label_map(label)
        if ph in self.phonemes:
            return ph
        return self._model_index()[2].get(ph, ph)

    def names_of(self, labels: Iterable[str]) -> list[str]:
        """:meth:`name_of` of each label, in order."""
        seen: dict[str, str] = {}
        return [seen.get(lab) or seen.setdefault(lab, self.name_of(lab)) for lab in labels]

    def model_phoneme(self, name: str) -> str:
        """The inventory phoneme a key or label name stands for (its label-map reading), by
        which its classes are found; a name nothing reads stays itself."""
        return self._model_index()[1].get(name) or self.label_map(name)

    def _model_index(self) -> tuple[Any, dict[str, str], dict[str, str]]:
        """``(stamp, key -> model phoneme, model phoneme -> key)``, rebuilt when the keys or
        the label map change; a phoneme's key is itself, else the first key reading as it."""
        lm = self.label_map
        stamp = (tuple(self.phonemes), id(lm), lm.alphabet, lm.strip_stress, lm.rest_labels,
                 tuple(lm.groups.items()))
        if self._index is None or self._index[0] != stamp:
            model_of = {k: lm(k) for k in self.phonemes}
            key_of: dict[str, str] = {}
            for k in sorted(self.phonemes, key=lambda k: (model_of[k] != k, k)):
                key_of.setdefault(model_of[k], k)
            self._index = (stamp, model_of, key_of)
        return self._index

    # -- values ------------------------------------------------------------------------
    def params(self, phoneme: str, channel: str) -> dict[str, float]:
        """All parameters of one phoneme on one channel: its own entry with the defaults
        filled in; without one, its nearest class's mean (module text); else the defaults."""
        own = self.phonemes.get(phoneme, {}).get(channel)
        if own is not None:
            return {**DEFAULTS, **own}
        _, members = self._class_of(phoneme, channel)
        if not members:
            return dict(DEFAULTS)
        rows = [{**DEFAULTS, **self.phonemes[m][channel]} for m in members]
        out = {}
        for name in PARAM_NAMES:
            vals = np.array([r[name] for r in rows], dtype=float)
            if np.all(vals == vals[0]):
                out[name] = float(vals[0])  # exact, without a round trip through log
            elif PARAM_SPECS[name].log_scale:
                out[name] = float(np.exp(np.mean(np.log(vals))))
            else:
                out[name] = float(np.mean(vals))
        return out

    def _class_of(self, phoneme: str, channel: str | None) -> tuple[str | None, tuple[str, ...]]:
        """The nearest class of ``phoneme`` with members in the preset (on ``channel``, or on
        any channel if None), and those members (keys of the preset); ``(None, ())`` if there
        is none."""
        key_of = self._model_index()[2]
        for key in class_chain(self.model_phoneme(phoneme)):
            members = tuple(
                m for m in (key_of.get(c, c) for c in class_members(key))
                if m != phoneme and m in self.phonemes
                and (channel in self.phonemes[m] if channel is not None else self.phonemes[m])
            )
            if members:
                return key, members
        return None, ()

    def resolve(self, label: str, channel: str | None = None) -> Resolution:
        """Where the values of a raw ``label`` come from (on ``channel``, or on any channel
        when None): its phoneme's own entry, a class, or the defaults."""
        ph = self.name_of(label)
        own = self.phonemes.get(ph)
        if own is not None and (channel in own if channel is not None else True):
            return Resolution(label, ph, "entry")
        key, members = self._class_of(ph, channel)
        if members:
            return Resolution(label, ph, "class", key, members)
        return Resolution(label, ph, "default")

    def resolutions(self, labels: Iterable[str]) -> list[Resolution]:
        """:meth:`resolve` for each distinct label of ``labels``, in order of appearance."""
        seen: dict[str, Resolution] = {}
        for lab in labels:
            if lab not in seen:
                seen[lab] = self.resolve(lab)
        return list(seen.values())

    def get(self, phoneme: str, channel: str, name: str) -> float:
        return float(self.params(phoneme, channel)[name])

    def set(self, phoneme: str, channel: str, name: str, value: float) -> None:
        """Set one value. A phoneme that took its class's values on this channel first gets
        them as its own entry, so the values not set stay where they were."""
        v = check_value(name, value)
        entry = self.phonemes.setdefault(phoneme, {})
        if channel not in entry:
            _, members = self._class_of(phoneme, channel)
            entry[channel] = self.params(phoneme, channel) if members else {}
        entry[channel][name] = v
        self.channels.setdefault(channel, {"unit": "mm"})

    def speaker_channel(self, channel: str) -> SpeakerChannel:
        """The speaker profile of ``channel`` (the identity if the preset has none)."""
        return self.speaker.get(channel, IDENTITY)

    def for_speaker(self, name: str) -> Preset:
        """A copy whose applied profile is speaker ``name``'s (:attr:`speakers`); KeyError
        saying which speakers there are if the preset has no profile of that name."""
        if name not in self.speakers:
            known = ", ".join(sorted(self.speakers)) or "none"
            raise KeyError(f"the preset has no profile of speaker {name!r} (it has: {known})")
        out = self.copy()
        out.speaker = dict(self.speakers[name])
        return out

    def copy(self) -> Preset:
        return Preset.from_json(self.to_json())

    def phoneme_names(self) -> list[str]:
        return sorted(self.phonemes)

    def missing(self, labels: Iterable[str]) -> list[str]:
        """Model phonemes of ``labels`` (after the label map) that resolve to nothing at all:
        no entry of their own and no class with a member in the preset (defaults used)."""
        return sorted({r.phoneme for r in self.resolutions(labels) if r.source == "default"})

    def from_classes(self, labels: Iterable[str]) -> list[Resolution]:
        """The labels of ``labels`` whose values come from a class (for reports)."""
        return [r for r in self.resolutions(labels) if r.source == "class"]

    def segment_params(
        self, labels: Sequence[str], channel: str, speech_rate: float | None = None,
        xp: Any = np,
    ) -> dict[str, Any]:
        """Per-segment parameter arrays (n,) for the model, from raw segment labels.

        The speech rate (phones/s) changes each target by ``T_rate * (rate - rate_ref)``.
        """
        p = self.channels_segment_params(labels, [channel], speech_rate)
        return {k: xp.asarray(v[0]) for k, v in p.items()}

    def channels_segment_params(
        self, labels: Sequence[str], channels: Sequence[str], speech_rate: float | None = None,
    ) -> dict[str, np.ndarray]:
        """:meth:`segment_params` of several channels at once, as (channels, n) arrays: the
        labels are looked up once per distinct label, and indexed once for all channels."""
        index: dict[str, int] = {}  # one lookup per distinct label
        idx = np.fromiter((index.setdefault(lab, len(index)) for lab in labels), dtype=np.intp,
                          count=len(labels))
        phonemes = [self.name_of(lab) for lab in index]
        table = np.asarray([[[vals[name] for name in PARAM_NAMES]
                             for vals in (self.params(ph, ch) for ph in phonemes)]
                            for ch in channels], dtype=float)
        table = table.reshape(len(channels), len(index), len(PARAM_NAMES))
        arrays = {name: table[:, idx, i] for i, name in enumerate(PARAM_NAMES)}
        if speech_rate is not None and self.rate_ref is not None:
            arrays["T"] = model.rate_adjusted_targets(arrays["T"], arrays["T_rate"],
                                                      speech_rate - self.rate_ref)
        return arrays

    # -- JSON --------------------------------------------------------------------------
    def to_json(self) -> dict[str, Any]:
        model: dict[str, Any] = {"variant": self.variant}
        if self.rate_ref is not None:
            model["rate_ref"] = self.rate_ref
        chans = {c: dict(self.channels.get(c, {"unit": "mm"})) for c in self.channel_names()}
        out: dict[str, Any] = {
            "format": FORMAT,
            "version": VERSION,
            "model": model,
            "channels": chans,
            "label_map": self.label_map.to_json(),
            "phonemes": {
                ph: {ch: {k: float(v) for k, v in vals.items()} for ch, vals in chs.items()}
                for ph, chs in sorted(self.phonemes.items())
            },
        }
        if self.speaker:  # optional: a preset without a profile is written as before
            order = list(CHANNELS)
            out["speaker"] = {
                ch: self.speaker[ch].to_json()
                for ch in sorted(self.speaker, key=lambda c: (
                    order.index(c) if c in order else len(order), c))
            }
        if self.speakers:
            out["speakers"] = {name: {ch: prof[ch].to_json() for ch in self._ordered(prof)}
                               for name, prof in sorted(self.speakers.items())}
        out["provenance"] = dict(self.provenance)
        return out

    @staticmethod
    def _ordered(channels: Iterable[str]) -> list[str]:
        order = list(CHANNELS)
        return sorted(channels, key=lambda c: (order.index(c) if c in order else len(order), c))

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
            or not 0 < rate_ref <= MAX_SPEECH_RATE
        ):
            raise ValueError(f"model.rate_ref must be a positive number up to "
                             f"{MAX_SPEECH_RATE:g}, not {brief(rate_ref)}")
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
        speaker_in = data.get("speaker", {}) or {}
        if not isinstance(speaker_in, Mapping):
            raise ValueError("speaker must be an object {channel: {\"offset_mm\", \"gain\"}}")
        speaker = {
            str(ch): SpeakerChannel.from_json(v, f"speaker.{ch}.") for ch, v in speaker_in.items()
        }
        speakers_in = data.get("speakers", {}) or {}
        if not isinstance(speakers_in, Mapping) or not all(
                isinstance(v, Mapping) for v in speakers_in.values()):
            raise ValueError("speakers must be an object {name: {channel: {\"offset_mm\", "
                             "\"gain\", \"rest_mm\"}}}")
        speakers = {str(name): {str(ch): SpeakerChannel.from_json(v, f"speakers.{name}.{ch}.")
                                for ch, v in prof.items()}
                    for name, prof in speakers_in.items()}
        return cls(
            phonemes=phonemes,
            channels={k: dict(v) for k, v in channels.items()},
            label_map=label_map,
            variant=variant,
            rate_ref=None if rate_ref is None else float(rate_ref),
            provenance=dict(prov),
            speaker=speaker,
            speakers=speakers,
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
