"""Tokens per phoneme, and which phonemes share values when some have too few.

A phoneme's values are only as good as its tokens (segments with data). :func:`token_counts`
counts them per channel; :func:`token_groups` decides, from ``options.tie`` and
``options.min_tokens``, which phonemes get values of their own, which move with the other
sparse phonemes of their class, and which keep the seed.
"""

from __future__ import annotations

from collections.abc import Callable, Mapping, Sequence
from typing import Any

import numpy as np

from ..options import RefineOptions
from ..phonemes import LEVELS, phoneme_class


def token_counts(recs: Sequence[Any], phon_lists: Sequence[Sequence[str]], channel: str
                 ) -> dict[str, int]:
    """How many tokens (segments) of each phoneme have data on ``channel``: at least one
    finite frame inside the segment."""
    out: dict[str, int] = {}
    for r, pl in zip(recs, phon_lists, strict=True):
        y = r.channels.get(channel)
        if y is None:
            continue
        ok = np.isfinite(np.asarray(y, float))
        if not ok.any():
            continue
        times = np.asarray(r.times, float)
        cum = np.concatenate([[0], np.cumsum(ok)])
        starts = np.searchsorted(times, [s.start for s in r.phones], side="left")
        ends = np.searchsorted(times, [s.end for s in r.phones], side="left")
        for ph, a, b in zip(pl, starts, ends, strict=True):
            if cum[b] > cum[a]:
                out[ph] = out.get(ph, 0) + 1
    return out


def token_groups(tokens: Mapping[str, int], options: RefineOptions,
                 model_of: Callable[[str], str] | None = None,
                 ) -> tuple[dict[str, tuple[str, bool]], dict[str, str]]:
    """Which phonemes of a channel share values: ``{phoneme: (group, pooled)}`` for every
    phoneme that gets values from the data, and for the sparse ones (fewer tokens than
    ``options.min_tokens`` in their own group) where they went instead.

    A group is the phoneme itself (``tie`` ``"phoneme"``) or its class at ``tie_level``. A
    group with too few tokens is pooled with the other sparse groups of its class one level
    up, and so on up to the most general level (vowels, consonants); ``pooled`` says so
    (its members then move together, keeping the seed's differences). What is still too
    sparse at the top stays at the seed. ``model_of``: the inventory phoneme a name stands
    for, whose classes it has (:meth:`core.preset.Preset.model_phoneme`; default: itself)."""
    start = 0 if options.tie == "phoneme" else LEVELS.index(options.tie_level)
    need = options.min_tokens
    groups: dict[str, tuple[str, bool]] = {}
    notes: dict[str, str] = {}
    pending: dict[str, list[str]] = {}
    for ph in sorted(tokens):
        pending.setdefault(group_key(ph, start, model_of), []).append(ph)
    for level in range(start, len(LEVELS)):
        if level > start:
            merged: dict[str, list[str]] = {}
            for members in pending.values():
                for ph in members:
                    merged.setdefault(group_key(ph, level, model_of), []).append(ph)
            pending = merged
        left: dict[str, list[str]] = {}
        for key, members in pending.items():
            if sum(tokens[ph] for ph in members) >= need:
                for ph in members:
                    groups[ph] = (key, level > start)
                    if level > start:
                        notes[ph] = f"with the {_class_words(key)}"
            else:
                left[key] = members
        pending = left
    for members in pending.values():
        for ph in members:
            notes[ph] = "seed"
    return groups, notes


def group_key(phoneme: str, level: int, model_of: Callable[[str], str] | None = None) -> str:
    """The group of a phoneme (a preset's name) at ``level``: itself at level 0, else the
    class of the inventory phoneme it stands for (``model_of``), or itself if it has none."""
    if level == 0:
        return phoneme
    key = phoneme_class(phoneme if model_of is None else model_of(phoneme), level)
    return f"{LEVELS[level]}:{key or phoneme}"


def _class_words(key: str) -> str:
    """``"broad:labial consonant"`` -> ``"labial consonants"`` (for reports)."""
    name = key.split(":", 1)[-1]
    return name if name.endswith("s") else name + "s"
