"""A refinement's bounds: per parameter its range, whether it may move, its trust box."""

from __future__ import annotations

import math
from collections.abc import Callable, Mapping
from dataclasses import dataclass
from typing import Any

from .files import brief
from .params import PARAM_SPECS
from .preset import Preset
from .recording import is_rest
from .units import amount_text, range_text, value_text
from .values import check_value

#: parameters a refinement may change unless the session says otherwise (for every phoneme,
#: except the rest class's target, which is the recording's rest value by definition)
DEFAULT_FREE: tuple[str, ...] = ("T", "q_bw", "q_fw", "c_bw", "c_fw")

#: default trust half-widths around the seed: in the parameter's unit, except for the
#: log-scale rates ``q_bw``/``q_fw`` where it is a factor (the box is [q / f, q * f])
DEFAULT_TRUST: dict[str, float] = {
    "T": 15.0, "a": 1.0, "q_bw": 10.0, "q_fw": 10.0, "c_bw": 1.5, "c_fw": 1.5, "k_R": 1.0,
    "b_bw": 1.0, "b_fw": 1.0, "p_bw": 4.0, "p_fw": 4.0, "dt": 0.05, "T_rate": 10.0,
}

#: the widest trust half-width (parameter unit) and trust factor (log-scale rates) accepted
_MAX_TRUST = 1e4
_MAX_TRUST_FACTOR = 1e8

BoundKey = tuple[str, str, str]  # (phoneme, channel, param); "*" = any phoneme / channel

#: the phoneme or channel of a bound entry that applies to all
WILDCARD = "*"


def finite_number(v: Any, where: str, allow_none: bool = False) -> float | None:
    if v is None and allow_none:
        return None
    if isinstance(v, bool) or not isinstance(v, (int, float)) or not math.isfinite(v):
        raise ValueError(f"{where} must be a finite number, not {brief(v)}")
    return float(v)


# -- bounds -------------------------------------------------------------------------------

@dataclass(frozen=True)
class ParamBound:
    """Bounds of one parameter in a refinement, whether it may change, and its trust box.

    ``trust``: half-width of the box around the seed the refinement may not leave (parameter
    unit; a factor >= 1 for ``q_bw``/``q_fw``); ``None`` = the default rule
    (:data:`DEFAULT_TRUST` times the settings' ``trust_scale``).
    """

    lower: float
    upper: float
    free: bool
    trust: float | None = None

    def to_json(self) -> dict[str, Any]:
        return {"lower": self.lower, "upper": self.upper, "free": self.free,
                "trust": self.trust}

    @classmethod
    def from_json(cls, data: Mapping[str, Any], where: str = "bound") -> ParamBound:
        """Validate one bounds entry; ValueError names the field. With a known ``param`` in
        ``data``, lower and upper must be values the parameter may take (a log-scale rate's
        lower bound above 0, ``k_R`` within [0, 1], ...: :func:`core.values.check_value`)."""
        if not isinstance(data, Mapping):
            raise ValueError(f"{where} must be an object")
        lo = finite_number(data.get("lower"), f"{where}.lower")
        hi = finite_number(data.get("upper"), f"{where}.upper")
        name = data.get("param")
        free = data.get("free", False)
        if not isinstance(free, bool):
            raise ValueError(f"{where}.free must be true or false")
        trust = finite_number(data.get("trust"), f"{where}.trust", allow_none=True)
        return check_bound(name if isinstance(name, str) else None, cls(lo, hi, free, trust),
                           where)


def check_bound(name: str | None, bound: ParamBound, where: str = "bound") -> ParamBound:
    """``bound`` if parameter ``name`` may have it, else ValueError saying what is wrong:
    lower and upper must be values the parameter may take (a log-scale rate's lower bound
    above 0, ``k_R`` within [0, 1], ...: :func:`core.values.check_value`), lower not above
    upper, a trust within its limits (a factor for a log-scale rate). The one check of a
    bound, wherever it comes from (a session file, the window). ``name`` None or unknown:
    the checks that need no parameter."""
    lo, hi, trust = bound.lower, bound.upper, bound.trust
    spec = PARAM_SPECS.get(name) if name is not None else None
    if spec is not None:
        check_value(spec.name, lo, f"{where}.lower: ")
        check_value(spec.name, hi, f"{where}.upper: ")
    if lo > hi:
        raise ValueError(f"{where}: lower {lo:g} is above upper {hi:g}")
    if trust is not None:
        if spec is not None and spec.log_scale:
            if not 1.0 <= trust <= _MAX_TRUST_FACTOR:
                raise ValueError(f"{where}.trust of {spec.name} is a factor: it must be "
                                 f"between 1 and {_MAX_TRUST_FACTOR:g}, not {trust:g}")
        elif not 0.0 < trust <= _MAX_TRUST:
            raise ValueError(f"{where}.trust must be positive and at most {_MAX_TRUST:g}, "
                             f"not {trust:g}")
    return bound


def outside_text(name: str, value: float, lower: float, upper: float) -> str:
    """What the refinement does with a value outside its bounds ("" inside)."""
    if lower <= value <= upper:
        return ""
    clipped = min(max(value, lower), upper)
    return (f"{value_text(name, value)} is outside its bounds "
            f"{range_text(name, lower, upper)}: the refinement starts from "
            f"{amount_text(name, clipped)}, the value clipped into the "
            "bounds")


def outside_bounds(preset: Preset, bound: Callable[[str, str, str], ParamBound]) -> list[str]:
    """Each value of ``preset`` outside its bounds (``bound(phoneme, channel, name)``: a
    session's), in words and in the units shown (``dt of B on LO: 7000 ms, its bounds
    [-500, 500] ms``): what an exported preset would carry that no refinement would give."""
    out = []
    for ph, chans in preset.phonemes.items():
        for ch, values in chans.items():
            for name, v in values.items():
                if name not in PARAM_SPECS:
                    continue
                b = bound(ph, ch, name)
                if not b.lower <= v <= b.upper:
                    out.append(f"{name} of {ph} on {ch}: "
                               f"{amount_text(name, v)}, its bounds "
                               f"{range_text(name, b.lower, b.upper)}")
    return out


def default_bound(phoneme: str, channel: str, name: str) -> ParamBound:
    """The SPEC table's bounds; free if ``name`` is in :data:`DEFAULT_FREE` (rest's T fixed:
    ``#``, or a name that reads as rest, such as ``_``)."""
    if name not in PARAM_SPECS:
        raise KeyError(f"unknown parameter {name!r}")
    s = PARAM_SPECS[name]
    free = name in DEFAULT_FREE and not (name == "T" and is_rest(phoneme))
    return ParamBound(s.lower, s.upper, free, None)


def default_trust(name: str, scale: float = 1.0) -> float:
    """The default trust half-width of a parameter (a factor for log-scale ones)."""
    t = DEFAULT_TRUST[name]
    return t ** scale if PARAM_SPECS[name].log_scale else t * scale




def bounds_to_json(bounds: Mapping[BoundKey, ParamBound]) -> list[dict[str, Any]]:
    """A session's explicit bounds as its JSON list of ``{phoneme, channel, param, ...}``."""
    return [{"phoneme": ph, "channel": ch, "param": n, **b.to_json()}
            for (ph, ch, n), b in sorted(bounds.items())]


def bounds_from_json(data: Any) -> dict[BoundKey, ParamBound]:
    """Read a session's ``bounds`` list back; ValueError names the entry that is wrong."""
    if not isinstance(data, list):
        raise ValueError("bounds must be a list of {phoneme, channel, param, ...}")
    bounds: dict[BoundKey, ParamBound] = {}
    for i, b in enumerate(data):
        where = f"bounds[{i}]"
        if not isinstance(b, Mapping):
            raise ValueError(f"{where} must be an object")
        ph, ch, n = b.get("phoneme"), b.get("channel"), b.get("param")
        if not all(isinstance(v, str) for v in (ph, ch, n)):
            raise ValueError(f"{where} needs phoneme, channel and param strings")
        if n not in PARAM_SPECS:
            raise ValueError(f"{where}: unknown parameter {n!r}")
        bounds[(ph, ch, n)] = ParamBound.from_json(b, where)
    return bounds
