"""Signal conditioning of recorded channels: the finite runs a series is made of.

A recorded series has gaps (NaN: a dropout, a break, padding). Everything that works on
neighbouring samples (a derivative, a filter) works on each finite run on its own, so that a
gap stays a gap and nothing is made up across it.
"""

from __future__ import annotations

import numpy as np


def finite_runs(x: np.ndarray) -> list[tuple[int, int]]:
    """The ``(start, stop)`` index ranges of the runs of finite samples of a 1-D series, in
    order (``x[start:stop]`` is finite, its neighbours are not)."""
    ok = np.isfinite(np.asarray(x, dtype=float))
    if not ok.any():
        return []
    edges = np.diff(np.concatenate([[0], ok.view(np.int8), [0]]))
    starts = np.flatnonzero(edges == 1)
    stops = np.flatnonzero(edges == -1)
    return [(int(a), int(b)) for a, b in zip(starts, stops, strict=True)]
