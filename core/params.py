"""The model's per-phoneme, per-channel parameters: names, defaults, ranges (SPEC section 1)."""

from __future__ import annotations

from dataclasses import dataclass

#: Parameter names in their canonical order (the preset's field names).
PARAM_NAMES: tuple[str, ...] = (
    "T", "a", "q_bw", "q_fw", "c_bw", "c_fw", "k_R", "b_bw", "b_fw", "p_bw", "p_fw", "dt",
    "T_rate",
)


@dataclass(frozen=True)
class ParamSpec:
    """What a parameter means, its unit, default and the range a fit may use by default."""

    name: str
    meaning: str
    unit: str
    default: float
    lower: float
    upper: float
    log_scale: bool = False


#: The SPEC table. ``lower``/``upper`` are the default bounds of a refinement; open ends of the
#: SPEC's ranges are closed a little inside (``a`` > 0, ``q`` > 0, ``p`` > 0). ``T`` and ``dt``
#: have no natural range: ``T`` gets +-60 mm, ``dt`` +-0.5 s (the model also keeps every
#: target inside its segment). ``T_rate`` is the speech-rate slope of the target (section 5):
#: mm per unit of rate away from the preset's reference rate; 0 = "not at all".
PARAM_SPECS: dict[str, ParamSpec] = {
    s.name: s
    for s in (
        ParamSpec("T", "target (displacement from rest)", "mm", 0.0, -60.0, 60.0),
        ParamSpec("a", "dominance magnitude", "", 1.0, 1e-3, 1.0),
        ParamSpec("q_bw", "backward dominance rate", "s^-c", 20.0, 1e-2, 1e4, True),
        ParamSpec("q_fw", "forward dominance rate", "s^-c", 20.0, 1e-2, 1e4, True),
        ParamSpec("c_bw", "backward exponent (activation)", "", 1.0, 0.3, 4.0),
        ParamSpec("c_fw", "forward exponent (release)", "", 1.0, 0.3, 4.0),
        ParamSpec("k_R", "temporal resistance coefficient", "", 0.0, 0.0, 1.0),
        ParamSpec("b_bw", "backward shape amplitude", "", 0.0, -1.0, 1.0),
        ParamSpec("b_fw", "forward shape amplitude", "", 0.0, -1.0, 1.0),
        ParamSpec("p_bw", "backward shape exponent", "", 1.0, 0.05, 8.0),
        ParamSpec("p_fw", "forward shape exponent", "", 1.0, 0.05, 8.0),
        ParamSpec("dt", "target offset from the segment midpoint", "s", 0.0, -0.5, 0.5),
        ParamSpec("T_rate", "target change per unit of speech rate", "mm/(1/s)", 0.0, -20.0, 20.0),
    )
}

DEFAULTS: dict[str, float] = {n: s.default for n, s in PARAM_SPECS.items()}

#: Channel names (SPEC section 2), in display order, with their meaning.
CHANNELS: dict[str, str] = {
    "LO": "lip opening (upper-lower lip distance)",
    "ULO": "upper lip vertical position",
    "LLO": "lower lip vertical position",
    "ULP": "upper lip protrusion",
    "LLP": "lower lip protrusion",
    "LW": "lip width (rounding)",
    "JO": "jaw opening",
}

VARIANTS: tuple[str, ...] = ("monotone", "printed")
DEFAULT_VARIANT = "monotone"


def half_dominance_time(q: float, c: float) -> float:
    """Time (s) from the target at which ``exp(-q |tau|^c)`` falls to one half."""
    return float((0.6931471805599453 / q) ** (1.0 / c))
