"""The figures of many recordings under values that keep changing, computed again only
where the model's inputs changed.

A slider step changes one phoneme on one channel; of a corpus of 500 recordings only those
that have the phoneme then have another trajectory on that channel. :class:`SamplesCache`
keeps each recording's :class:`core.metrics.ChannelSamples` per channel with the inputs
the model took for them — the values of each of its distinct labels (as
:meth:`core.preset.Preset.params` gives them for the entry :meth:`~core.preset.Preset.name_of`
names), the speech rate and the reference rate, the variant, the speaker profile and the
rest value — and computes them again when those differ: the same samples as
:func:`core.metrics.channel_samples`, bit for bit, without evaluating what cannot have
changed. A recording is known by identity (its labels and data do not change in place: an
edit makes a new one).
"""

from __future__ import annotations

import weakref
from collections.abc import Sequence
from typing import Any

from .metrics import ChannelSamples, channel_samples, recording_rate
from .params import PARAM_NAMES
from .preset import Preset


class SamplesCache:
    """:func:`core.metrics.channel_samples` of recordings, kept per recording and channel
    while the model's inputs for them stay the same (see the module text). Recordings are
    held weakly: what was kept of one gone is dropped with it."""

    def __init__(self) -> None:
        self._kept: dict[tuple[int, str], tuple[Any, tuple[Any, ...], ChannelSamples | None]] = {}
        self._labels: dict[int, tuple[str, ...]] = {}  # each recording's distinct labels
        #: how many samples were computed (not found kept)
        self.computed = 0

    def samples(self, preset: Preset, recording: Any, channel: str) -> ChannelSamples | None:
        """The samples of ``recording`` on ``channel`` under ``preset`` (None: no channel)."""
        return self.samples_of(preset, [recording], channel)[0]

    def samples_of(self, preset: Preset, recordings: Sequence[Any], channel: str
                   ) -> list[ChannelSamples | None]:
        """:meth:`samples` of each recording (the values of each entry looked up once)."""
        values: dict[str, tuple[float, ...]] = {}

        def of(label: str) -> tuple[float, ...]:
            name = preset.name_of(label)
            v = values.get(name)
            if v is None:
                p = preset.params(name, channel)
                v = values[name] = tuple(p[n] for n in PARAM_NAMES)
            return v

        shared = (preset.variant, preset.rate_ref, preset.speaker_channel(channel))
        out: list[ChannelSamples | None] = []
        for rec in recordings:
            if channel not in rec.channels:
                out.append(None)
                continue
            rid = id(rec)
            key = (shared, float(rec.rest.get(channel, 0.0)), recording_rate(rec, preset),
                   tuple(of(lab) for lab in self._distinct(rec)))
            kept = self._kept.get((rid, channel))
            if kept is not None and kept[0]() is rec and kept[1] == key:
                out.append(kept[2])
                continue
            s = channel_samples(preset, rec, channel)
            self.computed += 1
            self._kept[(rid, channel)] = (weakref.ref(rec), key, s)
            out.append(s)
        return out

    def _distinct(self, rec: Any) -> tuple[str, ...]:
        rid = id(rec)
        labels = self._labels.get(rid)
        if labels is None:
            labels = self._labels[rid] = tuple(dict.fromkeys(s.label for s in rec.phones))
            weakref.finalize(rec, self._drop, rid)
        return labels

    def _drop(self, rid: int) -> None:
        self._labels.pop(rid, None)
        for k in [k for k in self._kept if k[0] == rid]:
            del self._kept[k]
