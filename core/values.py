"""Which values a parameter may take: the SPEC's ranges and the magnitudes beyond which a
value is a damaged file, checked wherever a person or a file gives one (presets, bounds,
the parameter panel and table)."""

from __future__ import annotations

import math
from typing import Any

from .files import brief
from .params import DEFAULTS, PARAM_NAMES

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


def clamp_magnitude(name: str, value: float) -> float:
    """``value`` held within the magnitude :func:`check_value` accepts for ``name`` (a target
    dragged past the plot's edge stops there instead of being refused)."""
    cap = _MAGNITUDE.get(name)
    return value if cap is None else min(max(value, -cap), cap)


def value_range(name: str) -> tuple[float, float]:
    """The closed span around the values :func:`check_value` accepts for ``name`` (an open
    end, such as a rate's 0, is the span's end but refused itself)."""
    cap = _MAGNITUDE.get(name, math.inf)
    lo, hi, _, _ = _VALID.get(name, (None, None, False, False))
    return (-cap if lo is None else lo), (cap if hi is None else hi)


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
