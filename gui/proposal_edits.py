"""What was edited since a refinement started: the values a proposal's Accept keeps.

Plain data (no Qt): the document asks :func:`edited_since` and hands an :class:`Edits` to
the Accept command.
"""

from __future__ import annotations

import dataclasses

from core.params import PARAM_NAMES
from core.preset import Preset

#: one parameter: (phoneme, channel, name)
Key = tuple[str, str, str]


def edited_since(seed: Preset, current: Preset,
                 only: tuple[str, str] | None = None) -> dict[Key, float]:
    """The parameters whose value in ``current`` differs from ``seed`` (what was edited since
    a refinement started from ``seed``), with their current values; ``only``: of that one
    (phoneme, channel)."""
    out: dict[Key, float] = {}
    phonemes = [only[0]] if only else sorted({*seed.phonemes, *current.phonemes})
    for ph in phonemes:
        channels = [only[1]] if only else sorted({*seed.phonemes.get(ph, {}),
                                                  *current.phonemes.get(ph, {})})
        for ch in channels:
            was, now = seed.params(ph, ch), current.params(ph, ch)
            out.update({(ph, ch, n): now[n] for n in PARAM_NAMES if now[n] != was[n]})
    return out


def key_names(keys: list[Key], most: int = 6) -> str:
    """``B/LO/T, AH/LO/q_bw`` (the first ``most``, then how many more)."""
    names = ["/".join(k) for k in keys]
    more = len(names) - most
    return ", ".join(names[:most]) + (f" and {more} more" if more > 0 else "")


@dataclasses.dataclass(frozen=True)
class Edits:
    """What was edited since a proposal's refinement started from its seed: parameter
    values, and the model variant (None: the seed's)."""

    values: dict[Key, float] = dataclasses.field(default_factory=dict)
    variant: str | None = None

    def __bool__(self) -> bool:
        return bool(self.values) or self.variant is not None

    def names(self) -> str:
        """``B/LO/T, the model variant (printed)``."""
        bits = [key_names(sorted(self.values))] if self.values else []
        if self.variant is not None:
            bits.append(f"the model variant ({self.variant})")
        return ", ".join(bits)
