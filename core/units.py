"""The unit a person reads and types each parameter in, and the one conversion to it.

The model, the preset and session files keep SPEC section 1's units (``dt`` in seconds);
everything shown or typed (the Parameters panel, the table of parameters and what it copies
and pastes, the messages about values and bounds) uses :data:`UNITS`: ``dt`` in ms, ``T``
in mm, the rates in s^-c. :func:`shown` and :func:`stored` are the only conversions.
"""

from __future__ import annotations

from .params import PARAM_SPECS

#: the unit each parameter is shown and typed in ("" = a pure number)
UNITS: dict[str, str] = {"T": "mm", "dt": "ms", "q_bw": "s\u207b\u1d9c", "q_fw": "s\u207b\u1d9c",
                         "T_rate": "mm/(1/s)"}
#: shown = stored x scale
_SCALE: dict[str, float] = {"dt": 1000.0}
#: decimals shown of each parameter's value in its unit
DECIMALS: dict[str, int] = {"T": 2, "dt": 1, "a": 3, "q_bw": 2, "q_fw": 2, "c_bw": 3,
                            "c_fw": 3, "k_R": 3, "b_bw": 3, "b_fw": 3, "p_bw": 3, "p_fw": 3,
                            "T_rate": 2}


def unit(name: str) -> str:
    """The unit ``name`` is shown in ("" for a pure number)."""
    return UNITS.get(name, "")


def scale(name: str) -> float:
    """Shown value per stored value (1000 for ``dt``: ms per s)."""
    if name not in PARAM_SPECS:
        raise KeyError(f"unknown parameter {name!r}")
    return _SCALE.get(name, 1.0)


def shown(name: str, value: float) -> float:
    """A stored value in the unit it is shown in."""
    return float(value) * scale(name)


def stored(name: str, value: float) -> float:
    """A value typed in its shown unit, in the unit the model and the files keep."""
    return float(value) / scale(name)


def header(name: str) -> str:
    """A column header: the name and its unit, ``dt (ms)``."""
    u = unit(name)
    return f"{name} ({u})" if u else name


def name_of_header(text: str) -> str:
    """The parameter a header names (``dt (ms)`` -> ``dt``); the text itself otherwise."""
    return text.split("(", 1)[0].strip()


def header_unit_ok(text: str) -> bool:
    """Whether a header's unit (``dt (ms)``: ms), if it gives one, is the unit its parameter
    is shown in (a rate's may be written ``s^-c``, as SPEC section 1 does)."""
    name = name_of_header(text)
    if "(" not in text or name not in PARAM_SPECS:
        return True
    given = text.split("(", 1)[1].rsplit(")", 1)[0].replace(" ", "")
    same = {unit(name).replace(" ", "")}
    if scale(name) == 1.0:
        same.add(PARAM_SPECS[name].unit.replace(" ", ""))
    return given in same


def number_text(name: str, value: float, decimals: int | None = None) -> str:
    """A stored value as a short text in its shown unit: its decimals without trailing
    zeros (``10000``, ``0.5``, ``-500``)."""
    d = DECIMALS.get(name, 3) if decimals is None else decimals
    text = f"{shown(name, value):.{d}f}"
    if "." in text:
        text = text.rstrip("0").rstrip(".")
    return "0" if text == "-0" else text


def amount_text(name: str, value: float) -> str:
    """A stored value in its shown unit, with the unit: ``-12.5 ms``."""
    u = unit(name)
    return number_text(name, value) + (f" {u}" if u else "")


def value_text(name: str, value: float) -> str:
    """A stored value with its name and unit, ``dt = -12.5 ms``."""
    return f"{name} = {amount_text(name, value)}"


def range_text(name: str, lower: float, upper: float) -> str:
    """Bounds in the shown unit, ``[-500, 500] ms``."""
    u = unit(name)
    return (f"[{number_text(name, lower)}, {number_text(name, upper)}]"
            + (f" {u}" if u else ""))


def half_time_text(seconds: float) -> str:
    """A half-dominance time as the panel shows it: ms below 1 s, then s; beyond 100 s
    (the dominance is flat over any utterance) "> 100 s"."""
    if not seconds < 100.0:
        return "t\u00bd > 100 s"
    if seconds < 0.9995:
        return f"t\u00bd {seconds * 1000:.0f} ms"
    return f"t\u00bd {seconds:.3g} s"


#: the longest texts :func:`half_time_text` gives (a label holding them is wide enough)
HALF_TIME_WIDEST: tuple[str, ...] = (half_time_text(0.999), half_time_text(99.9),
                                     half_time_text(1e6))
