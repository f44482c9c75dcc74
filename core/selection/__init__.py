"""Model selection by cross-validation over utterances, then a refit on everything.

A fit is a statistical estimate (:mod:`core.refine`: the squared residuals summed over the
frames under a noise sd, a prior of fixed strength towards the seed). What is left to choose
is how strong that prior is and which parameters may move, and no fit can choose them from
its own residuals: those always prefer a weaker prior and more freedom. So :func:`select`
judges every :class:`Candidate` of a grid the usual way:

1. **Folds.** The fit recordings (utterances) are dealt into K folds (:func:`folds`, every
   utterance wholly inside one; K = :data:`MAX_FOLDS` at most, one utterance a fold below).
2. **Cross-validation.** For each fold, the grid is fitted on the other folds and each
   candidate's preset predicts the fold's utterances, which it has not seen. A channel's
   cross-validated RMSE is pooled over all folds' frames; its spread is the sd of the
   folds' RMSEs. The grid is a path (:func:`start_of`): a candidate starts where a simpler
   one ended, so a weaker prior or more freedom goes on from the stronger, simpler fit (a
   continuation, which also keeps a fit away from local minima far from the seed).
3. **Choice.** Per channel the candidate with the lowest cross-validated RMSE
   (:func:`choose`), if it beats the seed fold by fold, beyond the standard error of the
   differences and by :data:`MARGIN`; else the seed. Cross-validation needs at least
   :data:`MIN_GROUPS` utterances to choose from: with fewer, no fold can say much about the
   next utterance, and the seed is kept.
4. **Refit.** The path is fitted again on all fit recordings, and each channel takes its
   chosen candidate's values. The cross-validated RMSE is the error to expect on new speech.

Recordings with the role ``validate`` (and held-out spans) take no part in any of this: they
judge the final preset, and with the validation guard a channel they find worse keeps the
seed. A session with fewer than :data:`MIN_GROUPS` fit utterances has too little to
cross-validate on: the seed is kept and the result says so (Refine still fits them with the
session's own settings).

The noise sd of each channel is estimated once, from a targets-only fit on all fit
recordings, and then held for every fit of the selection, so that one candidate's prior means
the same in every fold.
"""

from __future__ import annotations

import math
import threading
import time
from collections.abc import Sequence
from dataclasses import replace
from functools import partial

import numpy as np

from ..options import RefineOptions
from ..parallel import InProcess, Mapper
from ..refine import RefineResult, Status, with_rate_reference
from ..session import Session
from .grid import (
    DOMINANCE,
    GRID,
    MARGIN,
    MAX_FOLDS,
    MIN_GROUPS,
    NOISE_PRIOR,
    RESISTANCE,
    TARGETS,
    Candidate,
    Named,
    ProgressFn,
    bounds_for,
    choose,
    folds,
    start_of,
)
from .outcome import combined_result, seed_kept, too_few
from .path import (
    CandidateRow,
    FitPath,
    Sums,
    clean,
    estimate_noise,
    fold_fits,
    kind_of,
    num,
)


def select(
    session: Session,
    fit: Sequence[Named],
    validation: Sequence[Named],
    options: RefineOptions,
    grid: Sequence[Candidate] = GRID,
    progress: ProgressFn | None = None,
    cancel: threading.Event | None = None,
    margin: float = MARGIN,
    n_folds: int = MAX_FOLDS,
    speakers: dict[str, str] | None = None,
    by_speaker: bool = False,
    min_groups: int = MIN_GROUPS,
    mapper: Mapper | None = None,
) -> RefineResult:
    """Choose per channel the candidate of ``grid`` with the lowest RMSE cross-validated over
    the utterances of ``fit``, refit it on all of them, and judge the result on
    ``validation`` (see the module docstring). ``options`` gives everything a candidate does
    not set (channels, backend, offsets, noise, the validation guard). ``groups``: one name
    per fit part that folds keep together (default: each part its own, an utterance).
    ``progress`` gets the refinement's reports with ``stage`` (``"fold 2 of 5"``,
    ``"refit"``), ``candidate``, ``of`` and ``label``, and ``done`` of ``total``: the
    candidates' fits done of all (folds and refit). ``mapper`` (:mod:`core.parallel`) runs
    the folds' fits, one task per fold (default: in this process, one after the other); the
    figures are the same whichever runs them. With fewer than :data:`MIN_GROUPS` groups the
    seed is kept and ``result.selection["method"]`` says ``"none"`` and why."""
    t0 = time.perf_counter()
    channels = list(options.channels)
    seed = with_rate_reference(session.preset, [r for _, r in fit], options)
    fit = [(n, r) for n, r in fit if r.phones]
    groups = [(speakers or {}).get(n, n) if by_speaker else n for n, _ in fit]
    parts = folds(groups, n_folds)
    if len(set(groups)) < max(min_groups, 2):
        return too_few(session, seed, fit, validation, options, len(set(groups)),
                       "speaker" if by_speaker else "utterance", speakers, t0, min_groups)
    # the shapes first (any noise will do: it changes no size), then the noise, estimated
    # in the targets' shape, then the noise held for every fit
    path = FitPath(session, seed, replace(options, noise_mm=1.0), cancel, progress, speakers)
    trains = [[p for i, p in enumerate(fit) if i not in set(held)] for held in parts]
    noise_kind = Candidate(NOISE_PRIOR, "phoneme", TARGETS)
    path.plan([noise_kind, *grid], {"fit": [*trains, fit]})
    noise = estimate_noise(session, seed, fit, options, cancel, speakers,
                           path.shapes[(kind_of(noise_kind), "fit")])
    path.options = replace(options, noise_mm=noise)
    rows = [CandidateRow(c) for c in grid]
    sums = [Sums(channels) for _ in grid]
    seed_sums = Sums(channels)
    seed_folds: dict[str, list[float]] = {c: [] for c in channels}
    mapper = mapper or InProcess()
    task = partial(fold_fits, path if mapper.local else path.detached(), grid, len(parts))

    def folds_done(n: int, total: int) -> None:
        if progress is not None and not mapper.local:  # in process, the fits report
            progress({"stage": f"fold {n} of {total} done", "done": n * len(grid),
                      "total": (total + 1) * len(grid)})

    found = mapper.map(task, list(enumerate(trains)), folds_done, cancel)
    for held, fold in zip(parts, found, strict=True):
        if fold is None or (cancel is not None and cancel.is_set()):
            break
        test = [fit[i] for i in held]
        for c, v in seed_sums.add(seed, test).items():
            seed_folds[c].append(v)
        presets, seconds = fold
        for j, preset in enumerate(presets):
            per = sums[j].add(seed if preset is None else preset, test)
            for c, v in per.items():
                rows[j].fold_rmse.setdefault(c, []).append(v)
        share = seconds / max(len(presets), 1)
        for row in rows:
            row.elapsed_s += share
    if cancel is not None and cancel.is_set():
        return seed_kept(session, seed, fit, validation, options, len(set(groups)),
                         "speaker" if by_speaker else "utterance", speakers, t0,
                         "cancelled during the cross-validation; the seed is kept",
                         Status.CANCELLED)
    for row, s in zip(rows, sums, strict=True):
        row.cv_rmse = s.rmse()
        row.cv_sd = {c: float(np.std(v, ddof=1)) if len(v) > 1 else math.nan
                     for c, v in row.fold_rmse.items()}
    seed_cv = seed_sums.rmse()
    chosen: dict[str, int] = {}
    for c in channels:
        j = choose([seed_cv[c]] + [r.cv_rmse.get(c, math.nan) for r in rows],
                   [seed_folds[c]] + [r.fold_rmse.get(c, []) for r in rows], margin)
        if j is not None:
            chosen[c] = j
    upto = max(chosen.values(), default=-1)
    refit = (path.fits(fit, grid, upto, "refit", "fit", validation,
                       (len(parts), len(parts) + 1, len(grid)), frozenset(chosen.values()))
             if upto >= 0 else [])
    results: dict[str, RefineResult] = {}
    for c, j in list(chosen.items()):
        if j < len(refit) and refit[j] is not None:
            results[c] = refit[j]
        else:
            chosen.pop(c)
    summary = {
        "method": "cross-validation", "folds": len(parts),
        "groups": "speaker" if by_speaker else "utterance", "n_groups": len(set(groups)),
        "noise_mm": {c: num(v) for c, v in noise.items()},
        "noise": {c: "set" if options.noise_of(c) is not None else "estimated"
                  for c in noise},
        "seed_cv_rmse_mm": clean(seed_cv),
        "seed_fold_rmse_mm": {c: [num(v) for v in vs] for c, vs in seed_folds.items()},
        "chosen": {c: (grid[chosen[c]].label if c in chosen else "seed") for c in channels},
        "chosen_candidate": {c: (grid[chosen[c]].to_json() if c in chosen else None)
                             for c in channels},
        "expected_rmse_mm": {c: num(rows[chosen[c]].cv_rmse[c] if c in chosen
                                     else seed_cv[c]) for c in channels},
        "expected_sd_mm": {c: num(rows[chosen[c]].cv_sd[c]) if c in chosen else None
                           for c in channels},
        "candidates": [r.to_json() for r in rows],
    }
    return combined_result(seed, fit, validation, options, results, summary, t0, cancel)



__all__ = ["DOMINANCE", "GRID", "MARGIN", "MAX_FOLDS", "MIN_GROUPS", "RESISTANCE", "TARGETS",
           "Candidate", "CandidateRow", "bounds_for", "choose", "estimate_noise", "folds", "select",
           "start_of"]
