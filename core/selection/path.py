"""Fitting a grid of candidates along its path on some utterances, and scoring them on
others: :class:`FitPath` (with the shapes that let every fold share its compiled functions),
:class:`Sums` (errors pooled over held-out folds), :class:`CandidateRow` (one candidate's
figures), :func:`estimate_noise`."""

from __future__ import annotations

import math
import threading
import time
from collections.abc import Sequence
from dataclasses import dataclass, field, replace
from typing import Any

from .. import metrics
from ..options import RefineOptions
from ..preset import Preset
from ..refine import (
    Problem,
    ProblemShape,
    RefineResult,
    Status,
    errors_on,
    prepare_problem,
    proposal_of,
    refine,
    residual_noise,
    solve_problem,
    speakers_list,
)
from ..session import Session
from .grid import (
    FTOL,
    MAX_ITER,
    NOISE_PRIOR,
    TARGETS,
    Candidate,
    Named,
    ProgressFn,
    bounds_for,
    start_of,
)


@dataclass
class CandidateRow:
    """How one candidate did: per channel its cross-validated RMSE (mm, pooled over the
    folds' frames), the sd of the folds' RMSEs and each fold's RMSE; and the time its fits
    took."""

    candidate: Candidate
    cv_rmse: dict[str, float] = field(default_factory=dict)
    cv_sd: dict[str, float] = field(default_factory=dict)
    fold_rmse: dict[str, list[float]] = field(default_factory=dict)
    elapsed_s: float = 0.0

    def to_json(self) -> dict[str, Any]:
        return {"candidate": self.candidate.to_json(), "label": self.candidate.label,
                "cv_rmse_mm": clean(self.cv_rmse), "cv_sd_mm": clean(self.cv_sd),
                "fold_rmse_mm": {c: [num(v) for v in vs] for c, vs in self.fold_rmse.items()},
                "elapsed_s": round(self.elapsed_s, 3)}


def num(v: float) -> float | None:
    return None if not math.isfinite(v) else round(float(v), 6)


def clean(d: dict[str, float]) -> dict[str, float | None]:
    return {k: num(v) for k, v in d.items()}

class Sums:
    """Squared errors and frame counts per channel, added up over held-out parts."""

    def __init__(self, channels: Sequence[str]) -> None:
        self.sse = dict.fromkeys(channels, 0.0)
        self.n = dict.fromkeys(channels, 0)

    def add(self, preset: Preset, parts: Sequence[Named]) -> dict[str, float]:
        """Add ``preset``'s errors on ``parts``; returns their RMSE per channel."""
        table = errors_on(preset, parts, list(self.sse))
        out = {}
        for c in self.sse:
            p = metrics.pooled_errors(per[c] for per in table.values() if c in per)
            if p is None or not p.n:
                out[c] = math.nan
                continue
            self.sse[c] += p.rmse_mm ** 2 * p.n
            self.n[c] += p.n
            out[c] = p.rmse_mm
        return out

    def rmse(self) -> dict[str, float]:
        return {c: math.sqrt(self.sse[c] / self.n[c]) if self.n[c] else math.nan
                for c in self.sse}


@dataclass
class FitPath:
    """What a fit along the grid needs: the session (bounds), the seed, the options every
    candidate shares (with the noise held), cancel, progress, and the shape each kind of
    candidate is padded to in each role (its folds share one, the refit has its own), so
    that each compiles once."""

    session: Session
    seed: Preset
    options: RefineOptions
    cancel: threading.Event | None
    progress: ProgressFn | None
    speakers: dict[str, str] | None = None
    shapes: dict[tuple[Any, str], ProblemShape] = field(default_factory=dict)

    def plan(self, grid: Sequence[Candidate], roles: dict[str, list[Sequence[Named]]]
             ) -> None:
        """The shapes of ``grid``'s kinds of candidate over each role's sets of parts: the
        buckets of the largest set, each as large as any set needs."""
        planned = set()
        for cand in grid:
            for role, sets in roles.items():
                structure = (cand.free, cand.tie, cand.tie_level, role)
                if structure in planned:
                    continue  # a prior's strength changes no size
                planned.add(structure)
                key = (kind_of(cand), role)
                known = self.shapes.get(key)  # another tie of the same parameters
                largest = max(sets, key=len)
                edges = ProblemShape(frames=known.frames if known is not None else
                                     self.problem(largest, cand, self.seed).shape.frames)
                shape = edges if known is None else known
                for parts in sets:
                    shape = shape.cover(self.problem(parts, cand, self.seed, shape=edges).shape)
                self.shapes[key] = shape

    def problem(self, parts: Sequence[Named], cand: Candidate, start: Preset,
                role: str | None = None, shape: ProblemShape | None = None) -> Problem:
        names = [n for n, _ in parts]
        if shape is None and role is not None:
            shape = self.shapes.get((kind_of(cand), role))
        return prepare_problem([r for _, r in parts], start,
                               bounds_for(self.session, cand.free), self.options_of(cand),
                               names, anchor=self.seed, shape=shape,
                               speakers=speakers_list(names, self.speakers))

    def detached(self) -> FitPath:
        """This path without cancel and progress, to be sent to another process."""
        return replace(self, cancel=None, progress=None)

    def fits(self, parts: Sequence[Named], grid: Sequence[Candidate], upto: int, what: str,
             role: str, validation: Sequence[Named] | None = None,
             step: tuple[int, int, int] = (0, 1, 0), judged: frozenset[int] = frozenset()
             ) -> list[Preset | RefineResult | None]:
        """Each candidate of ``grid[:upto + 1]`` fitted on ``parts`` along the path (None
        where a fit failed: the path goes on from the seed); ``role`` names the shape its
        problems are padded to. Each fit's proposal alone (a fold needs no more), but for
        the candidates ``judged``: their whole :class:`RefineResult`, judged on
        ``validation``. ``step``: (this run's number, the number of runs, the candidates per
        run) for the progress reports' ``done`` and ``total`` (candidates' fits)."""
        recs, names = [r for _, r in parts], [n for n, _ in parts]
        solver = self.options.solver()
        out: list[Preset | RefineResult | None] = []
        proposals: list[Preset | None] = []
        for k, cand in enumerate(grid[: upto + 1]):
            if self.cancel is not None and self.cancel.is_set():
                break
            j = start_of(grid, k)
            current = self.seed if j is None or proposals[j] is None else proposals[j]

            def report(info: dict[str, Any], k: int = k, cand: Candidate = cand) -> None:
                if self.progress is not None:
                    self.progress({**info, "stage": what, "candidate": k + 1,
                                   "of": len(grid), "label": cand.label,
                                   "done": step[0] * step[2] + k, "total": step[1] * step[2]})

            opts = self.options_of(cand)
            if j is not None and proposals[j] is not None and "T" in grid[j].free:
                opts = replace(opts, t_first=False)  # its targets were fitted already
            problem = self.problem(parts, cand, current, role)
            found: Preset | RefineResult | None = None
            if k in judged:
                res = refine(recs, current, bounds_for(self.session, cand.free), opts,
                             progress=report, cancel=self.cancel, problem=problem,
                             solver=solver, names=names, validation=validation or (),
                             anchor=self.seed, speakers=self.speakers)
                if res.ok and res.status != Status.CANCELLED:
                    found = res
            elif problem.channels and problem.free:
                problem, sol = solve_problem(problem, opts, solver, cancel=self.cancel,
                                             progress=report)
                if sol.status.usable and sol.status != Status.CANCELLED:
                    found = proposal_of(problem, opts, current, sol)
            out.append(found)
            proposals.append(found.proposal if isinstance(found, RefineResult) else found)
        return out

    def options_of(self, cand: Candidate) -> RefineOptions:
        return replace(self.options, reg_lambda=cand.reg_lambda, tie=cand.tie,
                       tie_level=cand.tie_level, guard_validation=False, max_time_s=None,
                       ftol=max(self.options.ftol, FTOL),
                       max_iter=min(self.options.max_iter, MAX_ITER))

def fold_fits(path: FitPath, grid: Sequence[Candidate], n_folds: int,
              fold: tuple[int, Sequence[Named]]) -> tuple[list[Preset | None], float]:
    """The selection's task for one fold ``(k, its training parts)``: every candidate of
    ``grid`` fitted along the path (their proposals), and the seconds that took."""
    k, train = fold
    t0 = time.perf_counter()
    presets = path.fits(train, grid, len(grid) - 1, f"fold {k + 1} of {n_folds}", "fit",
                        step=(k, n_folds + 1, len(grid)))
    return [p if isinstance(p, Preset) or p is None else p.proposal for p in presets], \
        time.perf_counter() - t0


def kind_of(cand: Candidate) -> tuple[str, ...]:
    """What of a candidate decides its compiled functions, and so the shape its problems
    share: the parameters it frees (its ties only change how many vector entries they take,
    padded to the most)."""
    return cand.free


def estimate_noise(session: Session, seed: Preset, fit: Sequence[Named],
                   options: RefineOptions, cancel: threading.Event | None = None,
                   speakers: dict[str, str] | None = None,
                   shape: ProblemShape | None = None) -> dict[str, float]:
    """Per channel the noise sd (mm) a targets-only fit from ``seed`` on ``fit`` leaves (its
    residuals' RMS over the frames less its parameters), or the one ``options`` sets: the
    targets as the selection's fits free them (with their rate slopes where those are
    fitted). ``shape``: pad the problem so (to share the compiled functions of the
    selection's fits)."""
    opts = replace(options, reg_lambda=NOISE_PRIOR, tie="phoneme", tie_level="narrow",
                   guard_validation=False, max_time_s=None, ftol=max(options.ftol, FTOL))
    recs, names = [r for _, r in fit], [n for n, _ in fit]
    problem = prepare_problem(recs, seed, bounds_for(session, TARGETS), opts, names,
                              speakers=speakers_list(names, speakers), shape=shape)
    out = {ch: float(v) for ch, v in zip(problem.channels, problem.noise, strict=True)}
    if problem.free and problem.noise_estimated:
        problem, sol = solve_problem(problem, opts, opts.solver(), cancel=cancel)
        if sol.status.usable:
            noise = residual_noise(problem, sol)
            out = {ch: float(v) for ch, v in zip(problem.channels, noise, strict=True)}
    return out
