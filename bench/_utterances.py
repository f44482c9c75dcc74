"""Synthetic utterances for the benchmarks: a phone inventory with plausible parameters.

The inventory's values are drawn once from phonetically plausible ranges (vowels: wide, soft
dominances; consonants: narrower; bilabials and pauses block with k_R = 1). These are
synthetic and only serve to time the model.
"""

from __future__ import annotations

import numpy as np

from core.params import DEFAULTS, PARAM_NAMES

CHANNELS6 = ("LO", "ULO", "LLO", "ULP", "LLP", "JO")


def inventory(rng: np.random.Generator, n_phon: int = 40) -> dict[str, np.ndarray]:
    """Per-phoneme parameter arrays (6 channels x n_phon); phoneme 0 is the pause."""
    shape = (len(CHANNELS6), n_phon)
    p = {k: np.full(shape, v) for k, v in DEFAULTS.items()}
    vowel = rng.random(n_phon) < 0.4
    p["T"] = rng.uniform(-12, 12, shape)
    p["T"][:, 0] = 0.0
    p["a"] = rng.uniform(0.5, 1.0, shape)
    for side in ("bw", "fw"):
        p[f"q_{side}"] = np.where(vowel, 10 ** rng.uniform(1.3, 1.9, shape),
                                  10 ** rng.uniform(1.6, 2.3, shape))
        p[f"c_{side}"] = rng.uniform(0.7, 1.6, shape)
        p[f"b_{side}"] = rng.uniform(-0.3, 0.3, shape)
        p[f"p_{side}"] = rng.uniform(0.8, 3.0, shape)
    kr = rng.uniform(0.0, 0.6, n_phon)
    kr[[0, 1, 2, 3]] = 1.0  # pause and three bilabials
    p["k_R"] = np.broadcast_to(kr, shape).copy()
    return p


def utterance(rng: np.random.Generator, n: int, inv: dict[str, np.ndarray]):
    """(start, end, params (6, n)) for n phones, a pause every 8-20 phones."""
    n_phon = inv["T"].shape[1]
    ids = rng.integers(1, n_phon, n)
    gaps = np.cumsum(rng.integers(8, 21, n))
    ids[gaps[gaps < n]] = 0
    ids[0] = 0
    ids[-1] = 0
    dur = rng.uniform(0.045, 0.12, n)
    dur[ids == 0] = rng.uniform(0.1, 0.4, int((ids == 0).sum()))
    edges = np.concatenate([[0.0], np.cumsum(dur)])
    params = {k: inv[k][:, ids] for k in PARAM_NAMES}
    params["dt"] = rng.uniform(-0.2, 0.2, (len(CHANNELS6), n)) * dur
    return edges[:-1], edges[1:], params


def phone_names(n_phon: int) -> list[str]:
    """Names of the inventory's phonemes as a .pho file spells them: ``_`` (the pause), then
    letters only (a trailing digit would read as an ARPAbet stress mark)."""
    return ["_"] + [f"ph{chr(97 + i // 26)}{chr(97 + i % 26)}" for i in range(1, n_phon)]


def preset_json(inv: dict[str, np.ndarray]) -> dict:
    """The inventory as a preset object (the pause is the rest class ``#``)."""
    names = phone_names(inv["T"].shape[1])
    phonemes = {}
    for j, name in enumerate(names):
        phonemes["#" if j == 0 else name] = {
            ch: {k: float(inv[k][c, j]) for k in PARAM_NAMES if k not in ("dt", "T_rate")}
            for c, ch in enumerate(CHANNELS6)}
    return {"format": "coartic-preset", "version": 1, "model": {"variant": "monotone"},
            "channels": {ch: {"unit": "mm"} for ch in CHANNELS6}, "phonemes": phonemes}


def pho_text(rng: np.random.Generator, n: int, inv: dict[str, np.ndarray]) -> str:
    """A .pho text of n phones of the inventory (durations in whole ms, a pause every 8-20
    phones), as :func:`utterance` draws them."""
    return pho_of(rng, n, phone_names(inv["T"].shape[1]))


def pho_of(rng: np.random.Generator, n: int, names: list[str]) -> str:
    """A .pho text of n phones drawn from ``names`` (``names[0]`` the pause, one every 8-20
    phones; durations in whole ms, 45-120, pauses 100-400)."""
    ids = rng.integers(1, len(names), n)
    gaps = np.cumsum(rng.integers(8, 21, n))
    ids[gaps[gaps < n]] = 0
    ids[0] = ids[-1] = 0
    dur = np.rint(rng.uniform(45, 120, n))
    dur[ids == 0] = np.rint(rng.uniform(100, 400, int((ids == 0).sum())))
    return "".join(f"{names[i]} {int(d)}\n" for i, d in zip(ids, dur, strict=True))
