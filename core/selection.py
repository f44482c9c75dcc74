"""Model selection: refinements under several settings, judged on what they were not fitted on.

A refinement can always lower the error on its own recordings; what a curated preset needs is
a lower error on speech it has not seen. :func:`select` runs the refinement once per
:class:`Candidate` (how strongly it is pulled towards the seed, whether phonemes of a class
share their values, which parameters may move) on the session's fit parts, scores every
candidate's proposal on the validation parts, and keeps, channel by channel, the candidate
with the lowest validation RMSE — or the seed, where no candidate beats it. Each candidate
also stops early: it is refined in stages of growing iteration counts, and the stage after
which its validation error is lowest is the one kept.

The result is an ordinary :class:`core.refine.RefineResult` (its proposal combines the
chosen candidates) with the table of candidates in ``result.selection``.
"""

from __future__ import annotations

import math
import threading
import time
from collections.abc import Callable, Sequence
from dataclasses import dataclass, field, replace
from typing import Any

from . import metrics
from .bounds import ParamBound
from .options import RefineOptions
from .preset import Preset
from .recording import Recording
from .refine import ParamKey, RefineResult, Status, errors_on, refine
from .session import Session

#: parameters a candidate frees when it says "targets and dominance" / "targets only"
DOMINANCE = ("T", "q_bw", "q_fw", "c_bw", "c_fw")
TARGETS = ("T",)


@dataclass(frozen=True)
class Candidate:
    """One setting of the refinement to try: ``reg_lambda`` (pull towards the seed, see
    :class:`RefineOptions`), ``tie`` (``"phoneme"``: every phoneme its own values;
    ``"class"``: phonemes of a class share them; ``"shift"``: they move together) at
    ``tie_level`` (:data:`core.phonemes.LEVELS`) and ``free`` (the parameter names that may
    move, within the session's free flags)."""

    reg_lambda: float
    tie: str = "phoneme"
    free: tuple[str, ...] = DOMINANCE
    tie_level: str = "narrow"

    @property
    def label(self) -> str:
        what = "T" if self.free == TARGETS else "+".join(self.free)
        tie = self.tie if self.tie == "phoneme" else f"{self.tie} ({self.tie_level})"
        return f"λ={self.reg_lambda:g}, {tie}, {what}"

    def to_json(self) -> dict[str, Any]:
        return {"reg_lambda": self.reg_lambda, "tie": self.tie, "tie_level": self.tie_level,
                "free": list(self.free)}


#: the candidates :func:`select` tries by default. Not the full product of lambda x tie x
#: free parameters (24 fits, minutes on two cores): measured on the bundled recordings
#: (bench/generalise.py: leave one recording out and split halves), what carries over to
#: unseen speech is a strong pull towards the seed on the targets alone. Freeing the dominance
#: rates and exponents or dt, or lambda = 0, made held-out recordings worse (a plain
#: lambda = 0 fit: +60 to +100 % raw RMSE); a grid with them ended 4 % worse than the seed on
#: average. Among target-only grids, per-phoneme targets (with or without classes sharing
#: one value) gained 1 % on average but made one held-out part 50 % worse: a phoneme's
#: target learnt from one or two tokens does not carry over. One shift per broad class
#: (rounded vowels, labial consonants, ...) or per kind (vowels, consonants), learnt from
#: all their tokens, gained 2 % with no held-out part more than 9 % worse. So: shifts of
#: the targets, per broad class and per kind, the pull from 3 to 100.
GRID: tuple[Candidate, ...] = tuple(
    Candidate(lam, "shift", TARGETS, level) for lam in (3.0, 10.0, 30.0, 100.0)
    for level in ("kind", "broad"))

#: how much lower (relative) a candidate's validation RMSE must be than the seed's to be kept
#: instead of it: a small validation set cannot tell apart differences smaller than that
MARGIN = 0.05

#: iteration counts of the early-stopping stages (cumulative)
STAGES: tuple[int, ...] = (10, 40, 200)


@dataclass
class CandidateRow:
    """How one candidate did: per channel validation and fit RMSE (mm, pooled over frames),
    the stage kept (its iteration count), and the time it took."""

    candidate: Candidate
    validation_rmse: dict[str, float] = field(default_factory=dict)
    fit_rmse: dict[str, float] = field(default_factory=dict)
    stage: dict[str, int] = field(default_factory=dict)
    elapsed_s: float = 0.0
    status: str = ""

    def to_json(self) -> dict[str, Any]:
        def clean(d: dict[str, float]) -> dict[str, float | None]:
            return {k: (None if not math.isfinite(v) else round(v, 6)) for k, v in d.items()}

        return {"candidate": self.candidate.to_json(), "label": self.candidate.label,
                "validation_rmse_mm": clean(self.validation_rmse),
                "fit_rmse_mm": clean(self.fit_rmse), "stage": dict(self.stage),
                "elapsed_s": round(self.elapsed_s, 3), "status": self.status}


def _rmse(table: dict[str, dict[str, metrics.ErrorStats]], channels: Sequence[str]
          ) -> dict[str, float]:
    """Per channel RMSE pooled over the recordings of an error table (NaN without frames)."""
    out = {}
    for c in channels:
        p = metrics.pooled_errors(per[c] for per in table.values() if c in per)
        out[c] = math.nan if p is None else p.rmse_mm
    return out


def bounds_for(session: Session, free: tuple[str, ...]
               ) -> Callable[[str, str, str], ParamBound]:
    """The session's bounds with only the parameters named in ``free`` left free."""
    def bound(phoneme: str, channel: str, name: str) -> ParamBound:
        b = session.bound(phoneme, channel, name)
        return b if (name in free or not b.free) else replace(b, free=False)

    return bound


def _merge(seed: Preset, chosen: dict[str, Preset]) -> Preset:
    """The seed with each channel's values taken from the preset chosen for it."""
    out = seed.copy()
    for ch, p in chosen.items():
        for ph in p.phonemes:
            if ch in p.phonemes[ph]:
                for name, v in p.params(ph, ch).items():
                    if v != out.get(ph, ch, name):
                        out.set(ph, ch, name, v)
    return out


@dataclass
class _Best:
    """The best stage so far of one channel: its validation RMSE, the result, the candidate
    (-1 = the seed) and the stage's iteration count."""

    rmse: float
    result: RefineResult | None = None
    candidate: int = -1
    stage: int = 0


def select(
    session: Session,
    fit: Sequence[tuple[str, Recording]],
    validation: Sequence[tuple[str, Recording]],
    options: RefineOptions,
    grid: Sequence[Candidate] = GRID,
    stages: Sequence[int] = STAGES,
    progress: Callable[[dict[str, Any]], Any] | None = None,
    cancel: threading.Event | None = None,
    margin: float = MARGIN,
) -> RefineResult:
    """Refine under every candidate of ``grid`` and keep, per channel, the best on
    ``validation`` (see the module docstring). ``options`` gives everything a candidate
    does not set (channels, caps, backend, offsets); ``options.max_time_s`` caps the whole
    selection. Needs at least one validation part; raises ValueError otherwise."""
    if not validation:
        raise ValueError("model selection needs validation recordings (a recording with "
                         "role 'validate', or a fit span)")
    t0 = time.perf_counter()
    channels = list(options.channels)
    seed = session.preset.copy()
    names, recs = [n for n, _ in fit], [r for _, r in fit]
    val_seed = errors_on(seed, validation, channels)
    # the seed's score carries the margin: a candidate must beat it by that much
    best = {c: _Best(v * (1.0 - margin)) for c, v in _rmse(val_seed, channels).items()
            if math.isfinite(v)}
    rows: list[CandidateRow] = []
    last: RefineResult | None = None
    for k, cand in enumerate(grid):
        if cancel is not None and cancel.is_set():
            break
        row, t1 = CandidateRow(cand), time.perf_counter()
        bounds = bounds_for(session, cand.free)
        current, done = seed, 0
        own: dict[str, _Best] = {}

        def report(info: dict[str, Any], k: int = k, cand: Candidate = cand) -> None:
            if progress is not None:
                progress({**info, "candidate": k + 1, "of": len(grid), "label": cand.label})

        for it in stages:
            left = (None if options.max_time_s is None
                    else options.max_time_s - (time.perf_counter() - t0))
            if left is not None and left <= 0:
                break
            opts = replace(options, reg_lambda=cand.reg_lambda, tie=cand.tie,
                           tie_level=cand.tie_level,
                           max_iter=max(1, it - done), max_time_s=left,
                           guard_validation=False)  # the selection judges on validation
            res = refine(recs, current, bounds, opts, progress=report, cancel=cancel,
                         names=names, validation=validation, anchor=seed)
            last, done, current = res, it, res.proposal
            row.status = res.status.value
            if not res.ok:
                break
            better = False
            for c, v in _rmse(res.validation_after, channels).items():
                if math.isfinite(v) and v < own.get(c, _Best(math.inf)).rmse:
                    own[c] = _Best(v, res, k, it)
                    better = True
            if res.status == Status.CONVERGED or res.status.stopped_early or not better:
                break  # converged, out of time, or validation no better than a stage ago
        row.validation_rmse = {c: b.rmse for c, b in own.items()}
        row.stage = {c: b.stage for c, b in own.items()}
        row.fit_rmse = _rmse(errors_on(current, fit, channels), channels)
        row.elapsed_s = time.perf_counter() - t1
        rows.append(row)
        for c, b in own.items():
            if c in best and b.rmse < best[c].rmse:
                best[c] = b
    if last is None:
        raise ValueError("the selection was cancelled before its first candidate")
    return _combined(last, seed, fit, validation, channels, best, grid, rows, val_seed, t0)


def _combined(last: RefineResult, seed: Preset, fit: Sequence[tuple[str, Recording]],
              validation: Sequence[tuple[str, Recording]], channels: list[str],
              best: dict[str, _Best], grid: Sequence[Candidate], rows: list[CandidateRow],
              val_seed: dict[str, dict[str, metrics.ErrorStats]], t0: float) -> RefineResult:
    """One result for the channels' chosen candidates: their values, warnings and errors."""
    chosen = {c: b.result for c, b in best.items() if b.result is not None}
    proposal = _merge(seed, {c: r.proposal for c, r in chosen.items()})

    def mine(keys: Sequence[ParamKey], res: RefineResult) -> list[ParamKey]:
        return [k for k in keys if chosen.get(k.channel) is res]

    results = list({id(r): r for r in chosen.values()}.values())
    kept = ", ".join(f"{c} {grid[b.candidate].label if b.candidate >= 0 else 'seed'}"
                     for c, b in best.items())
    return replace(
        last, seed=seed, proposal=proposal,
        before=errors_on(seed, fit, channels), after=errors_on(proposal, fit, channels),
        validation_before=val_seed, validation_after=errors_on(proposal, validation, channels),
        at_bound=[k for r in results for k in mine(r.at_bound, r)],
        unmoved=[k for r in results for k in mine(r.unmoved, r)],
        bound_side={k: v for r in results for k, v in r.bound_side.items()
                    if chosen.get(k.channel) is r},
        stderr={k: v for r in results for k, v in r.stderr.items() if chosen.get(k.channel) is r},
        correlations=[t for r in results for t in r.correlations
                      if chosen.get(t[0].channel) is r],
        free=[k for r in results for k in mine(r.free, r)],
        elapsed_s=time.perf_counter() - t0,
        message=f"model selection over {len(rows)} candidate(s); kept {kept}",
        selection={
            "seed_validation_rmse_mm": {c: round(b, 6) for c, b in
                                        _rmse(val_seed, channels).items() if math.isfinite(b)},
            "chosen": {c: (grid[b.candidate].label if b.candidate >= 0 else "seed")
                       for c, b in best.items()},
            "candidates": [r.to_json() for r in rows],
        },
    )


__all__ = ["DOMINANCE", "GRID", "MARGIN", "STAGES", "TARGETS", "Candidate", "CandidateRow",
           "select"]
