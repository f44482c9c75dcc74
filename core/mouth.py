"""A drawable mouth from the articulatory channels: a frontal lip contour and a midsagittal
profile, in mm (numpy only; the GUI's mouth preview draws what this returns).

The channels are taken as **displacements from rest** (value - rest value, mm) and applied to
a neutral mouth (:data:`NEUTRAL`): so the same drawing serves every speaker and sensor
placement, as the model's targets do. A channel that is missing (absent, NaN) is drawn at
rest. Signs (as the bundled mappings give them): LO, LW, JO grow as the mouth opens, widens,
the jaw lowers; ULO / LLO are vertical positions (up positive); ULP / LLP grow forward.

Frontal view (x to the speaker's left, y up, origin at the mouth's centre): the opening is
``max(0, opening_mm + dLO)`` high at the centre, the mouth ``max(1, width_mm + dLW)`` wide.
Midsagittal profile (x forward, y up): the upper lip's edge at
``(edge_x_mm + dULP, opening_mm / 2 + dULO)``, the lower lip's at
``(edge_x_mm + dLLP, -opening_mm / 2 + dLLO)`` (lips that would pass through each other meet
halfway), the chin at ``(chin_x_mm, chin_y_mm - dJO)``.
"""

from __future__ import annotations

import math
from collections.abc import Mapping
from dataclasses import dataclass

import numpy as np


@dataclass(frozen=True)
class NeutralMouth:
    """The mouth at rest (mm)."""

    opening_mm: float = 6.0  # lip opening at the centre
    width_mm: float = 50.0  # corner to corner
    upper_lip_mm: float = 9.0  # upper lip's height (vermilion) at the centre
    lower_lip_mm: float = 10.0
    edge_x_mm: float = 10.0  # profile: how far forward the lips' edges are
    chin_x_mm: float = 8.0
    chin_y_mm: float = -30.0


NEUTRAL = NeutralMouth()

#: the nose in the profile (mm, x forward, y up), down to the subnasale
#: the profile's cut through the head (mm behind the face)
CUT_X = -6.0
NOSE = np.array([[-2.0, 34.0], [9.0, 28.0], [15.0, 22.0], [12.0, 19.0], [6.0, 18.0]])


@dataclass(frozen=True)
class MouthShape:
    """Contours of one instant (mm; closed polygons repeat their first point)."""

    opening_mm: float
    width_mm: float
    lips: np.ndarray  # (n, 2) frontal: the outer lip contour, closed
    opening: np.ndarray  # (m, 2) frontal: the inner contour (the mouth opening), closed
    nose: np.ndarray  # (k, 2) profile: the nose (fixed), ending where the upper lip hangs
    upper_lip: np.ndarray  # (k, 2) profile: the upper lip, closed
    lower_lip: np.ndarray  # (k, 2) profile: the lower lip and the chin below it, closed
    upper_edge: tuple[float, float]  # profile: the upper lip's edge (x forward, y up)
    lower_edge: tuple[float, float]
    chin: tuple[float, float]


def _d(displacement: Mapping[str, float], channel: str) -> float:
    v = displacement.get(channel)
    return float(v) if v is not None and math.isfinite(v) else 0.0


def mouth_shape(displacement: Mapping[str, float], neutral: NeutralMouth = NEUTRAL,
                points: int = 33) -> MouthShape:
    """The contours of a mouth whose channels are ``displacement`` from rest (mm)."""
    n = neutral
    opening = max(0.0, n.opening_mm + _d(displacement, "LO"))
    width = max(1.0, n.width_mm + _d(displacement, "LW"))
    half = width / 2.0
    x = np.linspace(-half, half, points)
    u = np.clip(1.0 - (x / half) ** 2, 0.0, 1.0)  # 1 at the centre, 0 at the corners
    inner = 0.5 * opening * u ** 0.6
    # the upper lip's outline dips at the centre (the Cupid's bow), the lower one is round
    bow = 1.0 - 0.25 * np.exp(-((x / (0.12 * width)) ** 2))
    upper_outer = inner + n.upper_lip_mm * u ** 0.5 * bow
    lower_outer = -inner - n.lower_lip_mm * u ** 0.5
    lips = np.concatenate([np.column_stack([x, upper_outer]),
                           np.column_stack([x[::-1], lower_outer[::-1]])])
    hole = np.concatenate([np.column_stack([x, inner]), np.column_stack([x[::-1], -inner[::-1]])])

    # profile
    uy = 0.5 * n.opening_mm + _d(displacement, "ULO")
    ly = -0.5 * n.opening_mm + _d(displacement, "LLO")
    if uy < ly:  # the lips cannot pass through each other: they meet halfway
        uy = ly = 0.5 * (uy + ly)
    ux = n.edge_x_mm + _d(displacement, "ULP")
    lx = n.edge_x_mm + _d(displacement, "LLP")
    cx, cy = n.chin_x_mm, n.chin_y_mm - _d(displacement, "JO")
    back = CUT_X  # where the profile's cut through the head is drawn
    hu, hl = n.upper_lip_mm, n.lower_lip_mm
    sub = NOSE[-1]  # the upper lip hangs from the nose (subnasale), which does not move
    upper = np.array([
        sub, [0.5 * (sub[0] + ux) + 1.0, uy + 1.1 * hu], [ux + 1.5, uy + 0.5 * hu],
        [ux, uy], [back, uy], [back, sub[1]], sub])
    lback = CUT_X
    lower = np.array([
        [lback, ly], [lx, ly], [lx + 1.5, ly - 0.5 * hl], [lx - 1.0, ly - hl],
        [0.5 * (lx + cx) - 3.0, 0.5 * (ly - hl + cy)], [cx + 1.0, cy + 4.0], [cx, cy],
        [cx - 4.0, cy - 5.0], [cx - 12.0, cy - 7.0], [lback, cy - 7.0], [lback, ly]])
    return MouthShape(opening, width, lips, hole, NOSE.copy(), upper, lower, (ux, uy),
                      (lx, ly), (cx, cy))
