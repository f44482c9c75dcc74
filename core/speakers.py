"""Speakers: who speaks in each recording, and what the recordings of one speaker share.

A recording's speaker is its :attr:`RecordingRef.speaker`, or the recording itself when the
session names none (then it shares nothing). The recordings of one speaker share:

* **a rest value** per channel (:func:`speaker_rest`): the median of the frames inside the
  rest-class phones of all of them. One recording's rest, the median of its own pauses, is
  fragile: two readings by one speaker can differ by several mm in lip opening at rest, and
  that alone makes a good preset look bad on the next reading. :func:`with_speaker_rest`
  gives each of a speaker's recordings the speaker's rest (a rest the user set for a
  recording stands);
* **an offset** per channel in speaker-adaptive fitting (:mod:`core.refine`);
* **a profile** in the fitted preset (:func:`core.adapt.speaker_profiles`).
"""

from __future__ import annotations

from collections.abc import Iterable, Sequence

import numpy as np

from .recording import Recording, is_rest
from .recording_refs import HELD_OUT, RecordingRef


def speaker_rest(recordings: Sequence[Recording]) -> dict[str, float]:
    """Per channel the median of the finite frames inside the rest-class phones of all of
    ``recordings`` together (each under its own label map); a channel with no such frame
    takes the median of the recordings' own rest values."""
    samples: dict[str, list[np.ndarray]] = {}
    own: dict[str, list[float]] = {}
    for rec in recordings:
        times = rec.times
        mask = np.zeros(times.shape, dtype=bool)
        for seg in rec.phones:
            if is_rest(seg.label, rec.label_map):
                mask |= (times >= seg.start - 1e-9) & (times < seg.end - 1e-9)
        for ch, values in rec.channels.items():
            v = np.asarray(values, float)[mask]
            samples.setdefault(ch, []).append(v[np.isfinite(v)])
            own.setdefault(ch, []).append(float(rec.rest.get(ch, 0.0)))
    out = {}
    for ch, parts in samples.items():
        v = np.concatenate(parts) if parts else np.zeros(0)
        out[ch] = float(np.median(v)) if v.size else float(np.median(own[ch]))
    return out


def with_speaker_rest(pairs: Iterable[tuple[RecordingRef, Recording]]
                      ) -> list[tuple[RecordingRef, Recording]]:
    """``pairs`` with every recording of a speaker who has several taking the speaker's rest
    (:func:`speaker_rest`) on each channel whose rest the user did not set for it."""
    pairs = list(pairs)
    groups: dict[str, list[int]] = {}
    for i, (ref, _) in enumerate(pairs):
        groups.setdefault(ref.speaker_name, []).append(i)
    out = list(pairs)
    for idx in groups.values():
        if len(idx) < 2:
            continue
        rest = speaker_rest([pairs[i][1] for i in idx])
        for i in idx:
            ref, rec = pairs[i]
            shared = {ch: v for ch, v in rest.items()
                      if ch in rec.channels and ch not in ref.rest_override}
            if shared:
                out[i] = (ref, rec.with_rest({**shared, **ref.rest_override}))
    return out


def part_speakers(pairs: Iterable[tuple[RecordingRef, Recording]]) -> dict[str, str]:
    """The speaker of every part :func:`core.recording_refs.fit_and_validation` can make of
    ``pairs``, by the part's name (the recording's id, or its held-out span's)."""
    out = {}
    for ref, _ in pairs:
        out[ref.id] = out[HELD_OUT.format(ref.id)] = ref.speaker_name
    return out


__all__ = ["part_speakers", "speaker_rest", "with_speaker_rest"]
