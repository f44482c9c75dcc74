"""Speaker adaptation: a per-channel offset and gain that map a frozen preset onto a speaker.

:func:`adapt` fits, per channel, the least-squares ``offset + gain * M`` of the preset's
trajectory M onto the data of the given recordings pooled (one offset and gain over all their
frames, each frame against its own recording's rest: :func:`core.metrics.pooled_figures`),
composes it with the profile the preset already carries, and returns a copy of the preset
carrying the new profile. Nothing else of the preset changes; the caller's preset is not
touched.

A channel is left as it was, with the reason, when it has fewer than ``min_frames`` finite
frames, or when the fitted gain is not plausible (``<= 0``: the model moves against the data;
or outside ``[1 / max_gain, max_gain]``).
"""

from __future__ import annotations

import enum
import math
from collections.abc import Mapping, Sequence
from dataclasses import dataclass
from typing import Any

import numpy as np

from .metrics import ErrorStats, channel_samples, pooled_figures
from .preset import Preset, Profile, SpeakerChannel

#: fewest finite frames (pooled) for which a channel is adapted
MIN_FRAMES = 50
#: a fitted gain outside [1 / MAX_GAIN, MAX_GAIN] is refused as implausible
MAX_GAIN = 5.0


class Outcome(enum.Enum):
    ADAPTED = "adapted"
    TOO_FEW_FRAMES = "too few frames"
    BAD_GAIN = "implausible gain"


@dataclass(frozen=True)
class ChannelAdaptation:
    """One channel: the pooled figures before (the preset as given) and after (the new
    profile), the profile carried before and after, and what happened."""

    channel: str
    outcome: Outcome
    reason: str
    before: ErrorStats
    after: ErrorStats
    profile_before: SpeakerChannel
    profile_after: SpeakerChannel

    def to_json(self) -> dict[str, Any]:
        return {"outcome": self.outcome.value, "reason": self.reason,
                "before": self.before.to_json(), "after": self.after.to_json(),
                "speaker_before": self.profile_before.to_json(),
                "speaker_after": self.profile_after.to_json()}


@dataclass(frozen=True)
class AdaptResult:
    """The adapted preset (a copy) and the per-channel outcomes, in channel order."""

    preset: Preset
    channels: dict[str, ChannelAdaptation]

    @property
    def adapted(self) -> list[str]:
        return [c for c, a in self.channels.items() if a.outcome is Outcome.ADAPTED]


def adapt(
    preset: Preset, recordings: Sequence[Any], channels: Sequence[str],
    min_frames: int = MIN_FRAMES, max_gain: float = MAX_GAIN,
) -> AdaptResult:
    """Fit the speaker profile of ``channels`` on ``recordings`` pooled (see the module
    docstring). A recording that lacks a channel does not count for it."""
    if min_frames < 2:
        raise ValueError(f"min_frames must be at least 2, not {min_frames}")
    if not (math.isfinite(max_gain) and max_gain > 1.0):
        raise ValueError(f"max_gain must be a number above 1, not {max_gain}")
    out = preset.copy()
    found: dict[str, tuple[ErrorStats, Outcome, str, SpeakerChannel]] = {}
    for ch in channels:
        samples = [s for r in recordings if (s := channel_samples(preset, r, ch)) is not None]
        before = pooled_figures(samples)
        old = preset.speaker_channel(ch)
        a = before.adapted
        if before.n < min_frames or a is None:
            found[ch] = (before, Outcome.TOO_FEW_FRAMES,
                         f"{before.n} finite frames (at least {min_frames} needed)", old)
            continue
        new = old.then(a.offset_mm, a.gain)
        if not (1.0 / max_gain <= new.gain <= max_gain):
            why = ("the model moves against the data" if a.gain <= 0
                   else "the model's movement is far from the data's in size")
            found[ch] = (before, Outcome.BAD_GAIN,
                         f"the best gain is {new.gain:.3g} (r = {before.corr:+.3f}): {why}; "
                         f"a gain must lie in [{1.0 / max_gain:.3g}, {max_gain:.3g}]", old)
            continue
        out.speaker[ch] = new
        found[ch] = (before, Outcome.ADAPTED, "", new)
    result = {}
    for ch, (before, outcome, reason, prof) in found.items():
        samples = [s for r in recordings if (s := channel_samples(out, r, ch)) is not None]
        result[ch] = ChannelAdaptation(ch, outcome, reason, before, pooled_figures(samples),
                                       preset.speaker_channel(ch), prof)
    return AdaptResult(out, result)


def speaker_profiles(
    preset: Preset, named: Sequence[tuple[str, Any]], channels: Sequence[str],
    speakers: Mapping[str, str] | None = None, min_frames: int = MIN_FRAMES,
    max_gain: float = MAX_GAIN,
) -> dict[str, Profile]:
    """A profile per speaker of the named recordings (``speakers``: recording name ->
    speaker; default: each recording its own): per channel the offset and gain :func:`adapt`
    fits on all of the speaker's recordings onto the bare model (the preset's own profile
    left out), and the speaker's rest (their recordings' median rest: one value when they
    share the speaker's rest, :func:`core.speakers.with_speaker_rest`). A channel :func:`adapt`
    leaves alone keeps offset 0 and gain 1."""
    bare = preset.copy()
    bare.speaker = {}
    groups: dict[str, list[Any]] = {}
    for name, rec in named:
        groups.setdefault((speakers or {}).get(name, name), []).append(rec)
    out: dict[str, Profile] = {}
    for spk, recs in groups.items():
        chans = [c for c in channels if any(c in r.channels for r in recs)]
        if not chans:
            continue
        res = adapt(bare, recs, chans, min_frames, max_gain)
        prof = {}
        for ch in chans:
            rest = float(np.median([r.rest[ch] for r in recs if ch in r.channels]))
            a = res.channels[ch]
            base = a.profile_after if a.outcome is Outcome.ADAPTED else SpeakerChannel()
            prof[ch] = SpeakerChannel(base.offset_mm, base.gain, rest)
        out[spk] = prof
    return out
