"""The free parameters of a refinement: typed keys and what each one carries.

A :class:`FreeParam` is one free model parameter of one phoneme on one channel (after lmfit's
``Parameter``): its key, seed, bounds, trust box, and the internal coordinate the solver
works in (the log for the log-scale rates ``q``, the value itself otherwise).
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from typing import NamedTuple

from ..params import PARAM_SPECS


class ParamKey(NamedTuple):
    """Which parameter: ``(phoneme, channel, name)``, e.g. ``ParamKey("AA", "LO", "T")``."""

    phoneme: str
    channel: str
    name: str


def to_internal(name: str, value: float) -> float:
    """``value`` of parameter ``name`` in internal coordinates (log for log-scale ones)."""
    return math.log(value) if PARAM_SPECS[name].log_scale else value


def from_internal(name: str, g: float) -> float:
    """The inverse of :func:`to_internal`."""
    return math.exp(g) if PARAM_SPECS[name].log_scale else g


@dataclass(frozen=True)
class FreeParam:
    """One free parameter of a prepared refinement.

    ``seed``: the value the trust box and the regularisation are centred on (the seed
    preset's, moved into the bounds if it was outside); ``lower`` / ``upper``: its bounds;
    ``g0``: the seed in internal coordinates; ``box``: the interval (internal coordinates) the
    fit may explore, the trust box around the seed intersected with the bounds; ``half``: the
    trust half-width (internal coordinates); ``start``: where the fit starts (internal
    coordinates; the seed unless a refinement goes on from another preset). ``members``: the
    phonemes whose value this parameter is, when phonemes of a class share one (``tie``);
    empty = the key's phoneme alone. ``offsets``: under ``tie: shift``, each member's value
    minus this parameter's, internal coordinates, aligned with :attr:`phonemes` (the members
    move together and keep these differences); empty = every member takes the value itself.
    """

    key: ParamKey
    seed: float
    lower: float
    upper: float
    g0: float
    box: tuple[float, float]
    half: float
    start: float | None = None
    members: tuple[str, ...] = ()
    offsets: tuple[float, ...] = ()

    @property
    def phonemes(self) -> tuple[str, ...]:
        """Every phoneme this parameter sets."""
        return self.members or (self.key.phoneme,)

    def values(self, g: float) -> dict[str, float]:
        """Each phoneme's value at internal coordinate ``g`` (within the bounds)."""
        if not self.offsets:
            v = self.from_internal(g)
            return {ph: v for ph in self.phonemes}
        return {ph: min(max(self.from_internal(g + off), self.lower), self.upper)
                for ph, off in zip(self.phonemes, self.offsets, strict=True)}

    @property
    def x0(self) -> float:
        """The starting point (internal coordinates)."""
        return self.g0 if self.start is None else self.start

    @property
    def name(self) -> str:
        return self.key.name

    @property
    def log_scale(self) -> bool:
        return PARAM_SPECS[self.key.name].log_scale

    @property
    def trust_lower(self) -> float:
        """The lower edge of the trust box (parameter unit)."""
        return self.from_internal(self.box[0])

    @property
    def trust_upper(self) -> float:
        """The upper edge of the trust box (parameter unit)."""
        return self.from_internal(self.box[1])

    def to_internal(self, value: float) -> float:
        return to_internal(self.key.name, value)

    def from_internal(self, g: float) -> float:
        return from_internal(self.key.name, g)

    def tolerance(self) -> float:
        """How close two values count as equal (a millionth of the trust box)."""
        return 1e-6 * max(self.trust_upper - self.trust_lower, 1e-12)
