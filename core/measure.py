"""Measurements of the tokens' gestures, per token and channel, for the data and the model.

For every token (:mod:`core.tokens`) and channel, twice (``source`` = ``data``, then
``model``): the gesture landmarks per MVIEW's findgest (:func:`core.kinematics.find_gesture`,
in the span :func:`core.tokens.gesture_span` around the token's central phone, at ``share``
of peak velocity), and from them

* ``duration_s``: offset - onset;
* ``time_to_peak_velocity_s``: peak velocity - onset;
* ``peak_velocity_mm_s``: the speed at the closing peak velocity;
* ``displacement_mm``: the position at the maximum constriction minus that at the onset;
* ``at_<landmark>_mm``: the position (mm, as recorded; the model as drawn: rest + F) at each
  landmark, linearly interpolated between frames.

The data's velocity is :func:`core.kinematics.velocity` of the recorded channel; the model's is
its exact derivative (:func:`core.kinematics.model_kinematics`). A landmark that is not found
is left empty, never invented, and ``missing`` says why (so does a figure that needs it). The
command line (``coartic measure``) and the window's tokens view write the same CSV through
:func:`write_csv`.
"""

from __future__ import annotations

import csv
import math
from collections.abc import Sequence
from pathlib import Path

import numpy as np

from .errors import UserError
from .files import atomic_write
from .kinematics import Gesture, find_gesture, model_kinematics, velocity
from .preset import Preset
from .recording import Recording
from .tokens import Token, check_query, find_tokens, gesture_span

LANDMARK_COLUMNS = ("onset", "peak_velocity", "max_constriction", "release", "offset")

#: the CSV's columns, in order (units in the names)
COLUMNS = (
    "query", "recording", "token", "phones", "phone", "phone_start_s", "phone_end_s",
    "channel", "source",
    *(f"{lm}_s" for lm in LANDMARK_COLUMNS),
    "duration_s", "time_to_peak_velocity_s", "peak_velocity_mm_s", "displacement_mm",
    *(f"at_{lm}_mm" for lm in LANDMARK_COLUMNS),
    "missing",
)

#: decimals per unit suffix
_DECIMALS = {"_s": 4, "_mm_s": 1, "_mm": 3}


def _text(column: str, value: float | None) -> str:
    if value is None or not math.isfinite(value):
        return ""
    for suffix in ("_mm_s", "_mm", "_s"):
        if column.endswith(suffix):
            return f"{value:.{_DECIMALS[suffix]}f}"
    return f"{value:g}"


def _diff(a: float | None, b: float | None) -> float | None:
    return None if a is None or b is None else a - b


def gesture_figures(gesture: Gesture, times: np.ndarray, x: np.ndarray
                    ) -> tuple[dict[str, float | None], list[str]]:
    """The figures of one gesture (columns without the token's), and why any is missing
    beyond the gesture's own reasons (a landmark where the curve has no sample)."""
    marks = {lm: getattr(gesture, lm) for lm in LANDMARK_COLUMNS}
    out: dict[str, float | None] = {f"{lm}_s": t for lm, t in marks.items()}
    why: list[str] = []
    at: dict[str, float | None] = {}
    for lm, t in marks.items():
        v = None if t is None else float(np.interp(t, times, x))
        if v is not None and not math.isfinite(v):
            why.append(f"no sample at the {lm.replace('_', ' ')} ({t:.4f} s)")
            v = None
        at[lm] = v
        out[f"at_{lm}_mm"] = v
    out["duration_s"] = _diff(marks["offset"], marks["onset"])
    out["time_to_peak_velocity_s"] = _diff(marks["peak_velocity"], marks["onset"])
    out["peak_velocity_mm_s"] = gesture.peak_speed
    out["displacement_mm"] = _diff(at["max_constriction"], at["onset"])
    return out, why


def token_rows(preset: Preset, recordings: Sequence[tuple[str, Recording]],
               tokens: Sequence[Token], channels: Sequence[str], query: str,
               share: float = 0.2) -> list[dict[str, str]]:
    """One row per token, channel and source (data, model), as the CSV writes them."""
    if not 0 < share < 1:
        raise UserError(f"the share of peak velocity must be between 0 and 1, not {share:g}")
    cache: dict[tuple[int, str], tuple[np.ndarray, ...] | None] = {}

    def curves(k: int, ch: str) -> tuple[np.ndarray, ...] | None:
        """(data, its velocity, model, its velocity) of recording k on ch (None: no ch)."""
        if (k, ch) not in cache:
            rec = recordings[k][1]
            x = rec.channels.get(ch)
            if x is None:
                cache[k, ch] = None
            else:
                f, v, _ = model_kinematics(preset, rec, ch)
                cache[k, ch] = (x, velocity(rec.times, x), f, v)
        return cache[k, ch]

    counter: dict[str, int] = {}
    rows: list[dict[str, str]] = []
    for tok in tokens:
        rec = recordings[tok.index][1]
        counter[tok.recording] = counter.get(tok.recording, 0) + 1
        head = {"query": query, "recording": tok.recording,
                "token": str(counter[tok.recording]),
                "phones": " ".join(s.label for s in tok.phones), "phone": tok.central.label,
                "phone_start_s": _text("_s", tok.central.start),
                "phone_end_s": _text("_s", tok.central.end)}
        span = gesture_span(tok, rec)
        for ch in channels:
            got = curves(tok.index, ch)
            for source in ("data", "model"):
                row = {c: "" for c in COLUMNS} | head | {"channel": ch, "source": source}
                if got is None:
                    row["missing"] = f"the recording has no channel {ch}"
                    rows.append(row)
                    continue
                x, v = got[:2] if source == "data" else got[2:]
                g = find_gesture(rec.times, x, v, span, share)
                figures, why = gesture_figures(g, rec.times, x)
                row.update({c: _text(c, val) for c, val in figures.items()})
                row["missing"] = "; ".join([w for w in (g.missing, *why) if w])
                rows.append(row)
    return rows


def measure(preset: Preset, recordings: Sequence[tuple[str, Recording]],
            queries: Sequence[str], channels: Sequence[str] | None = None,
            share: float = 0.2) -> list[dict[str, str]]:
    """The rows of every token of each query (a phoneme, or a sequence ``"AH B"``) in
    ``recordings`` (``(id, recording)`` pairs), on ``channels`` (default: every channel a
    recording has). UserError for a phoneme no recording has (naming it, with the session's
    phonemes) and for a channel no recording has."""
    from .params import CHANNELS

    recs = [rec for _, rec in recordings]
    have = [c for c in CHANNELS if any(c in r.channels for r in recs)]
    if channels is None:
        channels = have
    for ch in channels:
        if ch not in have:
            raise UserError(f"no recording of the session has the channel {ch!r} (they have "
                            f"{', '.join(have) or 'none'})")
    rows: list[dict[str, str]] = []
    for query in queries:
        names = check_query(preset, recs, query)
        tokens = find_tokens(preset, recordings, names)
        rows += token_rows(preset, recordings, tokens, channels, " ".join(names), share)
    return rows


def write_csv(path: str | Path, rows: Sequence[dict[str, str]]) -> None:
    """Write the rows (:data:`COLUMNS`) as CSV, atomically; UserError naming the file when it
    cannot be written (the folder missing, no permission)."""
    with atomic_write(path, newline="") as fh:
        w = csv.DictWriter(fh, fieldnames=COLUMNS, lineterminator="\n")
        w.writeheader()
        w.writerows(rows)
