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
from collections.abc import Callable, Sequence
from dataclasses import dataclass, field, replace
from typing import Any

import numpy as np

from . import metrics
from .bounds import WILDCARD, ParamBound
from .history import now_iso
from .labels import REST
from .options import RefineOptions
from .preset import Preset
from .recording import Recording
from .refine import (
    ParamKey,
    Problem,
    ProblemShape,
    RefineResult,
    Status,
    channel_statistics,
    errors_on,
    prepare_problem,
    proposal_of,
    refine,
    residual_noise,
    solve_problem,
    speakers_list,
    with_rate_reference,
)
from .session import Session

#: parameters a candidate frees when it says "targets and dominance" / "targets only"
DOMINANCE = ("T", "q_bw", "q_fw", "c_bw", "c_fw")
TARGETS = ("T",)

Named = tuple[str, Recording]
ProgressFn = Callable[[dict[str, Any]], Any]


@dataclass(frozen=True)
class Candidate:
    """One setting of the refinement to try: ``reg_lambda`` (the prior's strength in frames'
    worth of evidence, see :class:`RefineOptions`), ``tie`` (``"phoneme"``: every phoneme its
    own values, sparse ones pooled; ``"class"``: phonemes of a class share them; ``"shift"``:
    they move together) at ``tie_level`` (:data:`core.phonemes.LEVELS`) and ``free`` (the
    parameter names that may move, within the session's free flags)."""

    reg_lambda: float
    tie: str = "phoneme"
    free: tuple[str, ...] = DOMINANCE
    tie_level: str = "narrow"

    @property
    def label(self) -> str:
        """``"T+q+c, λ=100"``: what moves (``q`` and ``c`` both sides), the tie where
        phonemes do not each have their own, and the prior's strength."""
        what = {TARGETS: "T", DOMINANCE: "T+q+c"}.get(self.free, "+".join(self.free))
        tie = "" if self.tie == "phoneme" else f", {self.tie} ({self.tie_level})"
        return f"{what}{tie}, λ={self.reg_lambda:g}"

    def to_json(self) -> dict[str, Any]:
        return {"reg_lambda": self.reg_lambda, "tie": self.tie, "tie_level": self.tie_level,
                "free": list(self.free)}

    def follows(self, other: Candidate | None) -> bool:
        """Whether this candidate goes on from ``other``'s fit (the same tie)."""
        return (other is not None and other.tie == self.tie
                and other.tie_level == self.tie_level)


#: the candidates :func:`select` tries by default, in path order, from the simplest to the
#: freest: the targets alone under a prior from strong to weak, with two ties between (the
#: targets of a kind, vowels or consonants, or of a broad class moving by one shift, learnt
#: from all their tokens), then the targets with the dominance rates and exponents, again
#: from strong to weak. The prior's strengths are in frames' worth of evidence per parameter
#: moved by its trust half-width: 10^4 holds a parameter within a few hundredths of its
#: trust box of the seed on a few sentences; 10 lets a few hundred tokens decide. The
#: dominance stops at 10^2: on a hundred utterances of a known truth
#: (bench/learning_curve.py) 10 was never chosen, and took the most iterations of all.
GRID: tuple[Candidate, ...] = (
    Candidate(1e4, "phoneme", TARGETS),
    *(Candidate(1e2, "shift", TARGETS, level) for level in ("kind", "broad")),
    *(Candidate(lam, "phoneme", TARGETS) for lam in (1e3, 1e2, 10.0)),
    *(Candidate(lam, "phoneme", DOMINANCE) for lam in (1e3, 1e2)),
)

#: how much lower (relative) a candidate's cross-validated RMSE must be than the seed's to be
#: kept instead of it: differences smaller than that are within what a few folds can tell
MARGIN = 0.02

#: the most folds of a cross-validation (fewer utterances: one a fold)
MAX_FOLDS = 5
#: the fewest groups (utterances, or speakers) cross-validation chooses with. On the bundled
#: recordings (bench/generalise.py), folds of two or three sentences of other speakers
#: agreed on settings that then made the held-out parts worse
MIN_GROUPS = 5

#: the relative cost decrease at which a fit of the selection counts as converged, and its
#: iteration cap: each candidate goes on from the one before, so that the last digits of a
#: cost (its changes are in units of the noise variance) decide nothing
FTOL = 1e-6
MAX_ITER = 40

#: the prior's strength of the targets-only fit that estimates the noise sd
NOISE_PRIOR = 100.0


def folds(groups: Sequence[str], n_folds: int = MAX_FOLDS) -> list[list[int]]:
    """The indices of ``groups`` (one group name per item: an utterance, a speaker) dealt
    into folds, every group wholly inside one fold: groups by size, largest first, each into
    the fold with the fewest items so far (scikit-learn's ``GroupKFold``). At most
    ``n_folds`` folds, at most one per group; deterministic."""
    members: dict[str, list[int]] = {}
    for i, g in enumerate(groups):
        members.setdefault(g, []).append(i)
    k = min(n_folds, len(members))
    out: list[list[int]] = [[] for _ in range(k)]
    for _g, idx in sorted(members.items(), key=lambda kv: (-len(kv[1]), kv[0])):
        min(out, key=len).extend(idx)
    return [sorted(f) for f in out]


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
                "cv_rmse_mm": _clean(self.cv_rmse), "cv_sd_mm": _clean(self.cv_sd),
                "fold_rmse_mm": {c: [_num(v) for v in vs] for c, vs in self.fold_rmse.items()},
                "elapsed_s": round(self.elapsed_s, 3)}


def _num(v: float) -> float | None:
    return None if not math.isfinite(v) else round(float(v), 6)


def _clean(d: dict[str, float]) -> dict[str, float | None]:
    return {k: _num(v) for k, v in d.items()}


def bounds_for(session: Session, free: tuple[str, ...]
               ) -> Callable[[str, str, str], ParamBound]:
    """The session's bounds (ranges and trust boxes) with the parameters named in ``free``
    free and the others fixed: the selection decides which kinds of parameter move. What
    the session says of one phoneme (an entry naming it) stands, and so does the rest
    class's target, which is the rest value unless the session frees it."""
    def bound(phoneme: str, channel: str, name: str) -> ParamBound:
        b = session.bound(phoneme, channel, name)
        if name not in free:
            return replace(b, free=False) if b.free else b
        own = ((phoneme, channel, name) in session.bounds
               or (phoneme, WILDCARD, name) in session.bounds)
        if b.free or own or (phoneme == REST and name == "T"):
            return b
        return replace(b, free=True)

    return bound


class _Sums:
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
class _Path:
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
        for cand in grid:
            for role, sets in roles.items():
                key = (_kind(cand), role)
                if key in self.shapes:
                    continue
                largest = max(sets, key=len)
                edges = ProblemShape(frames=self.problem(largest, cand, self.seed).shape.frames)
                shape = edges
                for parts in sets:
                    shape = shape.cover(self.problem(parts, cand, self.seed, shape=edges).shape)
                self.shapes[key] = shape

    def problem(self, parts: Sequence[Named], cand: Candidate, start: Preset,
                role: str | None = None, shape: ProblemShape | None = None) -> Problem:
        names = [n for n, _ in parts]
        if shape is None and role is not None:
            shape = self.shapes.get((_kind(cand), role))
        return prepare_problem([r for _, r in parts], start,
                               bounds_for(self.session, cand.free), self.options_of(cand),
                               names, anchor=self.seed, shape=shape,
                               speakers=speakers_list(names, self.speakers))

    def fits(self, parts: Sequence[Named], grid: Sequence[Candidate], upto: int, what: str,
             role: str, validation: Sequence[Named] | None = None
             ) -> list[Preset | RefineResult | None]:
        """Each candidate of ``grid[:upto + 1]`` fitted on ``parts`` along the path (None
        where a fit failed: the path goes on from the seed); ``role`` names the shape its
        problems are padded to. Without ``validation``, each fit's proposal alone (a fold
        needs no more); with it, each fit's whole :class:`RefineResult`, judged on it."""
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
                                   "of": len(grid), "label": cand.label})

            opts = self.options_of(cand)
            if j is not None and proposals[j] is not None and "T" in grid[j].free:
                opts = replace(opts, t_first=False)  # its targets were fitted already
            problem = self.problem(parts, cand, current, role)
            found: Preset | RefineResult | None = None
            if validation is not None:
                res = refine(recs, current, bounds_for(self.session, cand.free), opts,
                             progress=report, cancel=self.cancel, problem=problem,
                             solver=solver, names=names, validation=validation,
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


def start_of(grid: Sequence[Candidate], k: int) -> int | None:
    """Which earlier candidate's fit candidate ``k`` of the path starts from (None: the
    seed): the latest with the same tie and the same free parameters (a weaker prior goes on
    from a stronger one), else the latest with the same tie and prior that frees fewer (more
    freedom goes on from the same prior's fit), else the seed."""
    cand = grid[k]
    same = [j for j in range(k) if cand.follows(grid[j])]
    for j in reversed(same):
        if grid[j].free == cand.free:
            return j
    for j in reversed(same):
        if grid[j].reg_lambda == cand.reg_lambda and set(grid[j].free) < set(cand.free):
            return j
    return None


def _kind(cand: Candidate) -> tuple[Any, ...]:
    """What of a candidate decides its problem's shape."""
    return (cand.free, cand.tie, cand.tie_level)


def estimate_noise(session: Session, fit: Sequence[Named], options: RefineOptions,
                   cancel: threading.Event | None = None,
                   speakers: dict[str, str] | None = None,
                   shape: ProblemShape | None = None) -> dict[str, float]:
    """Per channel the noise sd (mm) a targets-only fit on ``fit`` leaves (its residuals'
    RMS over the frames less its parameters), or the one ``options`` sets. ``shape``: pad
    the problem so (to share the compiled functions of the selection's fits)."""
    opts = replace(options, reg_lambda=NOISE_PRIOR, tie="phoneme", tie_level="narrow",
                   guard_validation=False, max_time_s=None, ftol=max(options.ftol, FTOL))
    recs, names = [r for _, r in fit], [n for n, _ in fit]
    problem = prepare_problem(recs, session.preset, bounds_for(session, TARGETS), opts, names,
                              speakers=speakers_list(names, speakers), shape=shape)
    out = {ch: float(v) for ch, v in zip(problem.channels, problem.noise, strict=True)}
    if problem.free and problem.noise_estimated:
        problem, sol = solve_problem(problem, opts, opts.solver(), cancel=cancel)
        if sol.status.usable:
            noise = residual_noise(problem, sol)
            out = {ch: float(v) for ch, v in zip(problem.channels, noise, strict=True)}
    return out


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
) -> RefineResult:
    """Choose per channel the candidate of ``grid`` with the lowest RMSE cross-validated over
    the utterances of ``fit``, refit it on all of them, and judge the result on
    ``validation`` (see the module docstring). ``options`` gives everything a candidate does
    not set (channels, backend, offsets, noise, the validation guard). ``groups``: one name
    per fit part that folds keep together (default: each part its own, an utterance).
    ``progress`` gets the refinement's reports with ``stage`` (``"fold 2 of 5"``,
    ``"refit"``), ``candidate``, ``of`` and ``label``. With fewer than :data:`MIN_GROUPS`
    groups the seed is kept and ``result.selection["method"]`` says ``"none"`` and why."""
    t0 = time.perf_counter()
    channels = list(options.channels)
    seed = with_rate_reference(session.preset, [r for _, r in fit], options)
    fit = [(n, r) for n, r in fit if r.phones]
    groups = [(speakers or {}).get(n, n) if by_speaker else n for n, _ in fit]
    parts = folds(groups, n_folds)
    if len(set(groups)) < max(min_groups, 2):
        return _too_few(session, seed, fit, validation, options, len(set(groups)),
                        "speaker" if by_speaker else "utterance", speakers, t0, min_groups)
    # the shapes first (any noise will do: it changes no size), then the noise, estimated
    # in the targets' shape, then the noise held for every fit
    path = _Path(session, seed, replace(options, noise_mm=1.0), cancel, progress, speakers)
    trains = [[p for i, p in enumerate(fit) if i not in set(held)] for held in parts]
    noise_kind = Candidate(NOISE_PRIOR, "phoneme", TARGETS)
    path.plan([noise_kind, *grid], {"fit": [*trains, fit]})
    noise = estimate_noise(session, fit, options, cancel, speakers,
                           path.shapes[(_kind(noise_kind), "fit")])
    path.options = replace(options, noise_mm=noise)
    rows = [CandidateRow(c) for c in grid]
    sums = [_Sums(channels) for _ in grid]
    seed_sums = _Sums(channels)
    seed_folds: dict[str, list[float]] = {c: [] for c in channels}
    for k, (held, train) in enumerate(zip(parts, trains, strict=True)):
        test = [fit[i] for i in held]
        for c, v in seed_sums.add(seed, test).items():
            seed_folds[c].append(v)
        t1 = time.perf_counter()
        presets = path.fits(train, grid, len(grid) - 1, f"fold {k + 1} of {len(parts)}",
                            "fit")
        for j, preset in enumerate(presets):
            per = sums[j].add(seed if preset is None else preset, test)
            for c, v in per.items():
                rows[j].fold_rmse.setdefault(c, []).append(v)
        share = (time.perf_counter() - t1) / max(len(presets), 1)
        for row in rows:
            row.elapsed_s += share
        if cancel is not None and cancel.is_set():
            break
    if cancel is not None and cancel.is_set():
        return _seed_kept(session, seed, fit, validation, options, len(set(groups)),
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
    refit = path.fits(fit, grid, upto, "refit", "fit", validation) if upto >= 0 else []
    results: dict[str, RefineResult] = {}
    for c, j in list(chosen.items()):
        if j < len(refit) and refit[j] is not None:
            results[c] = refit[j]
        else:
            chosen.pop(c)
    summary = {
        "method": "cross-validation", "folds": len(parts),
        "groups": "speaker" if by_speaker else "utterance", "n_groups": len(set(groups)),
        "noise_mm": {c: _num(v) for c, v in noise.items()},
        "noise": {c: "set" if options.noise_of(c) is not None else "estimated"
                  for c in noise},
        "seed_cv_rmse_mm": _clean(seed_cv),
        "seed_fold_rmse_mm": {c: [_num(v) for v in vs] for c, vs in seed_folds.items()},
        "chosen": {c: (grid[chosen[c]].label if c in chosen else "seed") for c in channels},
        "chosen_candidate": {c: (grid[chosen[c]].to_json() if c in chosen else None)
                             for c in channels},
        "expected_rmse_mm": {c: _num(rows[chosen[c]].cv_rmse[c] if c in chosen
                                     else seed_cv[c]) for c in channels},
        "expected_sd_mm": {c: _num(rows[chosen[c]].cv_sd[c]) if c in chosen else None
                           for c in channels},
        "candidates": [r.to_json() for r in rows],
    }
    return _result(seed, fit, validation, options, grid, chosen, results, summary, t0,
                   cancel)


def _key(v: float) -> float:
    return v if math.isfinite(v) else math.inf


def _se(values: Sequence[float]) -> float:
    """The standard error of the mean of ``values`` (0 for fewer than two)."""
    v = [x for x in values if math.isfinite(x)]
    return float(np.std(v, ddof=1) / math.sqrt(len(v))) if len(v) > 1 else 0.0


def choose(cv: Sequence[float], fold_rmse: Sequence[Sequence[float]],
           margin: float = MARGIN) -> int | None:
    """The candidate with the lowest cross-validated RMSE, if it beats the seed: ``cv[0]``
    is the seed's RMSE and ``cv[1:]`` the candidates', with ``fold_rmse`` their folds' (the
    seed's first). The best must beat the seed fold by fold, by more than the standard error
    of their differences, and by ``margin`` overall. Returns its index in ``cv[1:]``, or
    None for the seed."""
    best = min(range(1, len(cv)), key=lambda j: _key(cv[j]), default=None)
    if best is None or not math.isfinite(cv[best]) or not math.isfinite(cv[0]):
        return None
    diff = [a - b for a, b in zip(fold_rmse[best], fold_rmse[0], strict=True)
            if math.isfinite(a) and math.isfinite(b)]
    if not diff or np.mean(diff) + _se(diff) >= 0 or not cv[best] < cv[0] * (1 - margin):
        return None
    return best - 1


def _take_channel(target: Preset, source: Preset, channel: str) -> None:
    """``target`` takes ``source``'s values on ``channel`` wherever they differ."""
    for ph in source.phonemes:
        if channel in source.phonemes[ph]:
            for name, v in source.params(ph, channel).items():
                if v != target.get(ph, channel, name):
                    target.set(ph, channel, name, v)


def _result(seed: Preset, fit: Sequence[Named], validation: Sequence[Named],
            options: RefineOptions, grid: Sequence[Candidate], chosen: dict[str, int],
            results: dict[str, RefineResult], summary: dict[str, Any], t0: float,
            cancel: threading.Event | None) -> RefineResult:
    """The selection as one :class:`RefineResult`: per channel the values, bounds, standard
    errors and offsets of its chosen candidate's refit (the seed's where none was chosen),
    judged on ``validation``; with the validation guard a channel the validation finds worse
    goes back to the seed."""
    channels = list(options.channels)
    fitted = dict(results)  # what was fitted, whatever the guard then keeps
    proposal = seed.copy()
    for c, res in results.items():
        _take_channel(proposal, res.proposal, c)
    val_before = errors_on(seed, validation, channels)
    val_after = errors_on(proposal, validation, channels)
    kept: dict[str, tuple[float, float]] = {}
    if options.guard_validation and validation:
        for c in list(results):
            b = metrics.pooled_errors(per[c] for per in val_before.values() if c in per)
            a = metrics.pooled_errors(per[c] for per in val_after.values() if c in per)
            if b is not None and a is not None and a.rmse_mm > b.rmse_mm:
                kept[c] = (b.rmse_mm, a.rmse_mm)
                _take_channel(proposal, seed, c)
                results.pop(c)
                summary["chosen"][c] = "seed (the validation guard)"
                summary["expected_rmse_mm"][c] = summary["seed_cv_rmse_mm"].get(c)
                summary["expected_sd_mm"][c] = None
        if kept:
            val_after = errors_on(proposal, validation, channels)

    def mine(keys: Sequence[ParamKey], res: RefineResult) -> list[ParamKey]:
        return [k for k in keys if results.get(k.channel) is res]

    distinct = list({id(r): r for r in results.values()}.values())
    kept_text = ", ".join(f"{c} {summary['chosen'][c]}" for c in channels)
    offsets: dict[str, dict[str, float]] = {}
    for c, res in results.items():
        for rec, per in res.offsets.items():
            if c in per:
                offsets.setdefault(rec, {})[c] = per[c]
    proposal.provenance = dict(proposal.provenance)
    proposal.provenance["refined"] = {
        "time": now_iso(), "status": "converged", "channels": channels,
        "selection": "cross-validation",
        "chosen": {c: summary["chosen"][c] for c in channels}}
    return RefineResult(
        seed=seed, proposal=proposal, before=errors_on(seed, fit, channels),
        after=errors_on(proposal, fit, channels),
        at_bound=[k for r in distinct for k in mine(r.at_bound, r)],
        unmoved=[k for r in distinct for k in mine(r.unmoved, r)],
        stderr={k: v for r in distinct for k, v in r.stderr.items()
                if results.get(k.channel) is r},
        correlations=[t for r in distinct for t in r.correlations
                      if results.get(t[0].channel) is r],
        n_evals=sum(r.n_evals for r in distinct), n_jac=sum(r.n_jac for r in distinct),
        n_iter=max([r.n_iter for r in distinct] + [0]),
        elapsed_s=time.perf_counter() - t0,
        status=Status.CANCELLED if cancel is not None and cancel.is_set() else Status.CONVERGED,
        message=(f"cross-validated over {summary['folds']} folds of {summary['n_groups']} "
                 f"{summary['groups']}s, refitted on all of them; kept {kept_text}"),
        random_seed=options.random_seed, options=options,
        free=[k for r in distinct for k in mine(r.free, r)],
        bound_side={k: v for r in distinct for k, v in r.bound_side.items()
                    if results.get(k.channel) is r},
        per_channel={c: r.per_channel.get(c, {}) for c, r in results.items()},
        validation_before=val_before, validation_after=val_after,
        offsets=offsets, selection=summary, kept_seed=kept,
        statistics=_statistics(fitted, summary, channels),
    )


def _statistics(results: dict[str, RefineResult], summary: dict[str, Any],
                channels: Sequence[str]) -> dict[str, dict[str, Any]]:
    """Per channel its chosen candidate's refit's statistics (what it assumed and found),
    with the cross-validated error of what the channel keeps (the error to expect on new
    speech) and its spread over the folds."""
    out: dict[str, dict[str, Any]] = {}
    for c in channels:
        st = dict(results[c].statistics.get(c, {})) if c in results else {
            "noise_mm": summary["noise_mm"].get(c), "noise": "estimated"}
        st["noise"] = summary["noise"].get(c, st.get("noise"))
        st.update({"cv_rmse_mm": summary["expected_rmse_mm"].get(c),
                   "cv_sd_mm": summary["expected_sd_mm"].get(c),
                   "folds": summary["folds"], "chosen": summary["chosen"].get(c)})
        out[c] = st
    return out


def _too_few(session: Session, seed: Preset, fit: Sequence[Named],
             validation: Sequence[Named], options: RefineOptions, n_groups: int, unit: str,
             speakers: dict[str, str] | None, t0: float, need: int) -> RefineResult:
    """Fewer than :data:`MIN_GROUPS` groups: too few for cross-validation to choose from."""
    why = (f"{n_groups} fit {unit}{'' if n_groups == 1 else 's'}: too few to choose settings "
           f"by cross-validation (it needs at least {max(need, 2)}); the seed is kept")
    return _seed_kept(session, seed, fit, validation, options, n_groups, unit, speakers, t0,
                      why, Status.CONVERGED)


def _seed_kept(session: Session, seed: Preset, fit: Sequence[Named],
               validation: Sequence[Named], options: RefineOptions, n_groups: int, unit: str,
               speakers: dict[str, str] | None, t0: float, why: str, status: Status
               ) -> RefineResult:
    """A selection that keeps the seed (``why``): the result says so, with what a fit would
    have had to go on (the tokens, the noise the seed's residuals leave)."""
    channels = list(options.channels)
    recs, names = [r for _, r in fit], [n for n, _ in fit]
    statistics: dict[str, dict[str, Any]] = {}
    if recs:
        problem = prepare_problem(recs, seed, session, options, names,
                                  speakers=speakers_list(names, speakers))
        statistics = channel_statistics(problem, options)
    for st in statistics.values():
        st.update({"cv_rmse_mm": None, "cv_sd_mm": None, "folds": 0, "chosen": "seed",
                   "cv": why})
    before = errors_on(seed, fit, channels)
    val = errors_on(seed, validation, channels)
    return RefineResult(
        seed=seed, proposal=seed.copy(), before=before, after=before, at_bound=[],
        unmoved=[], stderr={}, correlations=[], n_evals=0, n_jac=0, n_iter=0,
        elapsed_s=time.perf_counter() - t0, status=status, message=why,
        random_seed=options.random_seed, options=options, validation_before=val,
        validation_after=val, statistics=statistics,
        selection={"method": "none", "why": why, "folds": 0, "n_groups": n_groups,
                   "groups": unit, "chosen": dict.fromkeys(channels, "seed"),
                   "chosen_candidate": dict.fromkeys(channels)})


__all__ = ["DOMINANCE", "GRID", "MARGIN", "MAX_FOLDS", "MIN_GROUPS", "TARGETS", "Candidate",
           "CandidateRow", "bounds_for", "choose", "estimate_noise", "folds", "select"]
