"""Guarded refinement: hand-tuned values seed a local least-squares fit that cannot run away.

:func:`refine` fits the free parameters of a preset to recordings and returns a
:class:`RefineResult` holding the untouched seed and the proposal; nothing changes until the
caller accepts (keeps ``result.proposal``). It never mutates its inputs and never raises for
numerical trouble: the outcome is in ``result.status`` (a :class:`core.solvers.Status`).

The problem (:mod:`.problem`)
    Residuals ``F(t) + rest - x(t)`` over every recording and chosen channel, NaN samples left
    out, each channel's residuals scaled by ``1 / sqrt(n)`` (so the cost is half the mean
    squared error, mm^2). Parameters are shared by model phoneme (after the label map) across
    recordings. Channels do not share parameters, so each channel is its own problem; all are
    solved together as one batch (and, with several starts, channels x starts).

The guards (:mod:`.params`, :mod:`.options`)
    * bounds (the session's, defaults from the SPEC table) and free/fixed flags;
    * a trust box around the seed: each parameter stays within its trust half-width of the
      seed (a factor for the log-scale rates ``q``), see :data:`core.session.DEFAULT_TRUST`;
    * optional regularisation ``reg_lambda``: adds ``lambda * sum(((g - g_seed) / w)^2)`` to
      the cost (``g`` = the parameter, or its log for ``q``; ``w`` = its trust half-width), so
      ``lambda`` is the mean-squared-error price (mm^2) of moving one parameter to the edge of
      its trust box;
    * iteration and time caps, cancellation through a :class:`threading.Event` polled once per
      iteration, and an abort (the seed is kept) when the cost is not finite.

Speed (:mod:`.functions`, :mod:`core.solvers`)
    Parameters are optimised in internal coordinates (log for ``q``) through a bound
    transform. The Jacobian is exact and cheap (see :mod:`.functions`). Recordings are padded
    to common segment and frame counts and mapped over, so the model is compiled once however
    many recordings there are. Compiled functions are cached by problem structure. The
    solver is given the problem in square-root form (:mod:`.normal`): the sums a
    Gauss-Newton step needs, added up recording by recording, so that memory does not grow
    with the frames, and computed once per step for the residuals and the Jacobian together.

The steps of :func:`refine`: prepare the problem, draw the starts, solve (the targets first,
then everything), keep each channel's best start, then report (:mod:`.result`).
"""

from __future__ import annotations

import dataclasses
import math
import threading
import time
from collections.abc import Callable, Mapping, Sequence
from typing import Any

import numpy as np

from .. import metrics, solvers
from ..adapt import speaker_profiles
from ..history import now_iso
from ..metrics import ErrorStats
from ..options import RefineOptions
from ..preset import Preset
from ..recording import Recording
from ..solvers import Solution, Solver, Status
from .functions import batch_arrays, problem_functions, shared_arrays, solver_functions
from .params import FreeParam, ParamKey
from .problem import (
    MIN_NOISE_MM,
    Batched,
    Bounds,
    BoundsFn,
    Problem,
    ProblemShape,
    Shared,
    prepare_problem,
    recording_names,
)
from .result import BOUND_SIDES, RefineResult, channel_statistics, statistics, where_they_ended

__all__ = [
    "BOUND_SIDES", "Batched", "Bounds", "BoundsFn", "FreeParam", "ParamKey", "Problem",
    "ProblemShape", "channel_statistics",
    "RefineOptions", "RefineResult", "Shared", "Status", "batch_arrays", "errors_on",
    "prepare_problem", "problem_functions", "proposal_of", "refine", "residual_noise",
    "shared_arrays", "solve_problem", "solver_functions", "with_rate_reference",
    "worse_on_validation",
]

ProgressFn = Callable[[dict[str, Any]], Any]

#: the targets-first stage stops once an accepted step gains less than this (relative): it
#: only places the targets for the full fit, whose first iterations move them again. Measured
#: on the demo session: 1e-6 saves ~10 iterations of a plateau at the stage's end against
#: options.ftol, at the same or lower final costs except one channel (LLP, +0.2%); 1e-4
#: ended LLO at a higher cost. Levenberg-Marquardt only: scipy's TRF ended the HPRC bench
#: fit at a higher cost with it.
_STAGE1_FTOL = 1e-6


def refine(
    recordings: Sequence[Any],
    preset: Preset,
    bounds: Bounds,
    options: RefineOptions | None = None,
    progress: ProgressFn | None = None,
    cancel: threading.Event | None = None,
    problem: Problem | None = None,
    solver: Solver | None = None,
    names: Sequence[str] | None = None,
    validation: Sequence[tuple[str, Recording]] = (),
    anchor: Preset | None = None,
    speakers: Mapping[str, str] | None = None,
) -> RefineResult:
    """Refine ``preset``'s free parameters on ``recordings``; returns seed and proposal.

    ``bounds``: a :class:`Session` (its :meth:`Session.bound`), a function
    ``(phoneme, channel, name) -> ParamBound``, a mapping of explicit bounds, or None for the
    defaults. ``progress`` is called from the calling thread about once per iteration with a
    dict (``iteration``, ``cost``, ``best_cost``, ``n_evals``, ``elapsed_s``, ``backend``).
    ``cancel``: set it from another thread to stop at the next iteration (status
    ``CANCELLED``; the proposal is the best point so far). ``problem``: a
    :func:`prepare_problem` result for these same arguments, to skip the set-up. ``solver``:
    a :mod:`core.solvers` solver; default the one of ``options.backend``. ``names``: the
    recordings' names in the result (default: their file names). ``validation``: named
    recordings (or parts of recordings, :func:`core.session.fit_and_validation`) the fit
    does not see, judged before and after (``result.validation_before`` / ``_after``).
    ``anchor``: the preset the trust box and the regularisation are centred on, when the fit
    goes on from ``preset`` (a staged refinement); default ``preset``. ``speakers``: the
    speaker of each recording by name (default: each recording its own): a speaker's
    recordings share one offset, and the proposal carries a profile per speaker
    (:func:`core.adapt.speaker_profiles`).

    Raises ValueError only for invalid ``options``; numerical trouble is in the status.
    """
    t0 = time.perf_counter()
    options = options or RefineOptions()
    seed = with_rate_reference(preset, recordings, options)
    if problem is None:
        given = recording_names(recordings) if names is None else list(names)
        problem = prepare_problem(recordings, seed, bounds, options, given, anchor,
                                  speakers=speakers_list(given, speakers))
    if solver is None:
        solver = options.solver()
    run = _Run(problem, options, seed, t0, solver.backend, list(validation), speakers)
    if not problem.channels or not problem.free:
        why = "nothing to fit: no free parameter on a channel with data"
        return run.finish(seed.copy(), Status.FAILED, why)
    if cancel is not None and cancel.is_set():
        return run.finish(seed.copy(), Status.CANCELLED, "cancelled before it started")
    try:
        problem, sol = solve_problem(problem, options, solver, t0, cancel, progress)
        run.problem = problem
    except Exception as exc:  # noqa: BLE001 - the caller gets a status, not a traceback
        return run.finish(seed.copy(), Status.FAILED, f"the solver failed: {exc}")
    if not sol.status.usable:
        return run.finish(seed.copy(), sol.status, sol.message, sol)
    proposal, g_best, rows, per_channel = _best_starts(problem, options, seed, sol)
    channels = problem.channels
    message = (f"{sol.message}; {len(problem.free)} free parameters on {', '.join(channels)}, "
               f"{len(problem.recordings)} recording(s)")
    if options.n_starts > 1:
        message += f", best of {options.n_starts} starts (random seed {options.random_seed})"
    proposal.provenance = dict(proposal.provenance)
    proposal.provenance["refined"] = {"time": now_iso(), "status": sol.status.value,
                                      "channels": list(channels), "backend": solver.backend}
    return run.finish(proposal, sol.status, message, sol, g_best, per_channel, rows)


def speakers_list(names: Sequence[str], speakers: Mapping[str, str] | None
                  ) -> list[str] | None:
    """The speaker of each of ``names`` (None: each its own)."""
    if speakers is None:
        return None
    return [speakers.get(n, n) for n in names]


def solve_problem(problem: Problem, options: RefineOptions, solver: Solver,
                  t0: float | None = None, cancel: threading.Event | None = None,
                  progress: ProgressFn | None = None, start: np.ndarray | None = None
                  ) -> tuple[Problem, Solution]:
    """Solve a prepared problem (every channel x start; ``start``: (C * S, P) where to begin
    instead of the problem's starts). Where the noise is estimated, up to
    :data:`NOISE_PASSES` solves, each going on from the last under the noise sd its residuals
    left. Returns the problem as last weighed, and the solution. May raise for a solver bug
    (:func:`refine` turns that into a status)."""
    t0 = time.perf_counter() if t0 is None else t0
    sol = _solve(problem, options, solver, t0, cancel, progress, start)
    for _ in range(NOISE_PASSES - 1):
        if not (problem.noise_estimated and sol.status.usable
                and not sol.status.stopped_early):
            break
        noise = residual_noise(problem, sol)
        if np.all(np.abs(noise / problem.noise - 1.0) <= NOISE_TOL):
            break
        # the data weighed under the noise the fit left: go on from where it ended
        scale = np.repeat((problem.noise / noise) ** 2, options.n_starts)
        problem = problem.with_noise(noise)
        sol = _continue(sol, _solve(problem, options, solver, t0, cancel, progress,
                                    start=sol.x), scale)
    return problem, sol


def proposal_of(problem: Problem, options: RefineOptions, seed: Preset, sol: Solution
                ) -> Preset:
    """The preset a usable solution proposes: ``seed`` with each channel's best start."""
    return _best_starts(problem, options, seed, sol)[0]


def with_rate_reference(preset: Preset, recordings: Sequence[Recording],
                        options: RefineOptions) -> Preset:
    """A copy of ``preset``; when the fit frees ``T_rate`` (``options.rates_fitted``) and the
    preset has no ``rate_ref``, the recordings' mean speech rate becomes it (the rate at
    which the targets are the preset's ``T``)."""
    seed = preset.copy()
    if seed.rate_ref is None:
        rates = [r for r in (metrics.recording_rate(x, seed) for x in recordings if x.phones)
                 if r is not None]
        if options.rates_fitted(rates):
            seed.rate_ref = round(sum(rates) / len(rates), 3)
    return seed


#: at most this many solves when the noise is estimated: each after the first weighs the
#: data under the noise sd the one before left (the first under the seed's residuals)
NOISE_PASSES = 3
#: the relative change of every channel's noise estimate below which it is left as it is
NOISE_TOL = 0.1


def residual_noise(problem: Problem, sol: Solution, keep_set: bool = True) -> np.ndarray:
    """(C,) the noise sd (mm) each channel's best start leaves: the RMS of its data
    residuals, over the frames less the free parameters and the recordings' offsets
    (``keep_set``: a channel whose noise the user set keeps it)."""
    C, S = len(problem.channels), sol.x.shape[0] // max(len(problem.channels), 1)
    out = np.array(problem.noise, float)
    if sol.residual is None:
        return out
    cost = sol.cost.reshape(C, S)
    best = np.nanargmin(np.where(np.isfinite(cost), cost, np.inf), axis=1)
    n_rows = sol.residual.shape[1] - problem.n_params
    for c in range(C):
        if keep_set and problem.noise_set and problem.noise_set[c]:
            continue  # the user's
        r = sol.residual[c * S + best[c], :n_rows] / problem.batched.wdata[c]
        n = float(problem.n_data[c])
        n_rec = int(sum((np.asarray(m[c]).sum(axis=1) > 0).sum()
                        for m in problem.batched.mask))
        dof = n - len(problem.params[c]) - n_rec * float(problem.batched.adapt[c])
        if n > 0:
            out[c] = max(math.sqrt(float(r @ r) / max(dof, 0.5 * n)), MIN_NOISE_MM)
    return out


def _continue(first: Solution, then: Solution, scale: np.ndarray) -> Solution:
    """``then``, a solve that went on from ``first``'s end under data weights ``scale``
    times ``first``'s (per batch row), with the counts of both and the cost at the seed
    under the new weights (the prior is zero there)."""
    return dataclasses.replace(then, cost0=first.cost0 * scale,
                               n_evals=then.n_evals + first.n_evals,
                               n_jac=then.n_jac + first.n_jac,
                               n_iter=then.n_iter + first.n_iter)


def _starts(problem: Problem, options: RefineOptions) -> np.ndarray:
    """(C * S, P) starting points: the seed, then perturbed seeds inside the box."""
    C, P = problem.x0.shape
    S = options.n_starts
    out = np.repeat(problem.x0, S, axis=0).reshape(C, S, P)
    if S > 1:
        rng = np.random.default_rng(options.random_seed)
        u = rng.uniform(-1.0, 1.0, size=(C, S - 1, P))
        pert = problem.x0[:, None, :] + u * options.perturb * problem.half[:, None, :]
        out[:, 1:, :] = np.clip(pert, problem.lo[:, None, :], problem.hi[:, None, :])
    return out.reshape(C * S, P)


def _solve(problem: Problem, options: RefineOptions, solver: Solver, t0: float,
           cancel: threading.Event | None, progress: ProgressFn | None,
           start: np.ndarray | None = None) -> Solution:
    """Solve every channel x start: first the targets alone (if asked and useful), then
    everything free from there. The counts of the two stages are added up. ``start``: (C *
    S, P) where to start instead (a fit that goes on: no targets-first stage)."""
    res_fn = solver_functions(problem.variant, problem.use_shape, problem.kinds)
    S = options.n_starts
    x0 = _starts(problem, options) if start is None else np.array(start, float)
    lo = np.repeat(problem.lo, S, axis=0)
    hi = np.repeat(problem.hi, S, axis=0)

    def remaining() -> float | None:
        if options.max_time_s is None:
            return None
        return max(options.max_time_s - (time.perf_counter() - t0), 1e-3)

    common = dict(batched=batch_arrays(problem, S),
                  shared=shared_arrays(problem), cancel=cancel, progress=progress)
    is_T = np.array([[k.name == "T" for k in ks] + [False] * (problem.n_params - len(ks))
                     for ks in problem.keys])
    is_T = np.repeat(is_T, S, axis=0)
    stage1 = None
    if (start is None and options.t_first and is_T.any()
            and not is_T[lo < hi].all()):  # more than the targets free (padding is fixed)
        # stage 1: the targets alone (same shapes: the others get an empty box)
        ftol = options.ftol
        if isinstance(solver, solvers.LevenbergMarquardt):
            ftol = max(ftol, _STAGE1_FTOL)
        stage1 = solver.solve(res_fn, x0, np.where(is_T, lo, x0), np.where(is_T, hi, x0),
                              max_iter=min(options.max_iter, 20), max_time_s=remaining(),
                              ftol=ftol, **common)
        if not stage1.status.usable or stage1.status.stopped_early:
            return stage1
        x0 = np.clip(stage1.x, lo, hi)
    sol = solver.solve(res_fn, x0, lo, hi, max_iter=options.max_iter,
                       max_time_s=remaining(), ftol=options.ftol, **common)
    if stage1 is None:
        return sol
    return dataclasses.replace(sol, n_evals=sol.n_evals + stage1.n_evals,
                               n_jac=sol.n_jac + stage1.n_jac, n_iter=sol.n_iter + stage1.n_iter,
                               cost0=stage1.cost0)


def _best_starts(problem: Problem, options: RefineOptions, seed: Preset, sol: Solution
                 ) -> tuple[Preset, np.ndarray, np.ndarray, dict[str, dict[str, Any]]]:
    """The proposal from each channel's best start; its internal coordinates (C, P), the
    batch row of each best start, and the per-channel summary."""
    C, P = problem.g0.shape
    S = options.n_starts
    cost = sol.cost.reshape(C, S)
    best = np.nanargmin(np.where(np.isfinite(cost), cost, np.inf), axis=1)
    g_best = sol.x.reshape(C, S, P)[np.arange(C), best]
    proposal = seed.copy()
    per_channel: dict[str, dict[str, Any]] = {}
    for c, ch in enumerate(problem.channels):
        for j, p in enumerate(problem.params[c]):
            if p.offsets:  # a class shift: each member keeps its difference
                g = min(max(float(g_best[c, j]), p.box[0]), p.box[1])
                moved = abs(p.from_internal(g) - p.from_internal(p.x0)) > p.tolerance()
                g_best[c, j] = g if moved else p.x0
                values = (p.values(g) if moved  # else the seed's exact values
                          else {ph: seed.get(ph, ch, p.name) for ph in p.phonemes})
            else:
                v = min(max(p.from_internal(float(g_best[c, j])), p.trust_lower),
                        p.trust_upper)
                if abs(v - seed.get(*p.key)) <= p.tolerance():
                    v = seed.get(*p.key)  # did not move: keep the seed's exact value
                g_best[c, j] = p.to_internal(v)
                values = dict.fromkeys(p.phonemes, v)
            for ph, v in values.items():
                proposal.set(ph, ch, p.name, v)
        per_channel[ch] = {
            "cost": float(cost[c, best[c]]), "cost_seed": float(sol.cost0[c * S]),
            "status": sol.statuses[c * S + int(best[c])].value, "best_start": int(best[c]),
            "n_free": len(problem.params[c]), "start_costs": [float(v) for v in cost[c]],
        }
    return proposal, g_best, np.arange(C) * S + best, per_channel


class _Run:
    """What :func:`refine` knows before it solves, to build the result at any exit."""

    def __init__(self, problem: Problem, options: RefineOptions, seed: Preset, t0: float,
                 backend: str, validation: list[tuple[str, Recording]],
                 speakers: Mapping[str, str] | None = None) -> None:
        self.problem, self.options, self.seed, self.t0 = problem, options, seed, t0
        self.backend, self.validation, self.speakers = backend, validation, speakers
        named = list(zip(problem.names, problem.recordings, strict=True))
        self.before = errors_on(seed, named, options.channels)
        self.validation_before = errors_on(seed, validation, options.channels)

    def finish(self, proposal: Preset, status: Status, message: str,
               sol: Solution | None = None, g_best: np.ndarray | None = None,
               per_channel: dict[str, dict[str, Any]] | None = None,
               rows: np.ndarray | None = None) -> RefineResult:
        problem, options = self.problem, self.options
        kept = self._guard(proposal) if status.usable else {}
        unmoved, at_bound, side = where_they_ended(problem.free_params, self.seed, proposal,
                                                   status.usable)
        # a channel the guard took back is at its seed, not "unmoved": its verdict says so
        unmoved = [k for k in unmoved if k[1] not in kept]
        stderr: dict[ParamKey, float] = {}
        corr: list[tuple[ParamKey, ParamKey, float]] = []
        if sol is not None and g_best is not None and rows is not None and status.usable:
            try:
                stderr, corr = statistics(problem, sol, rows, g_best, set(at_bound),
                                          options.corr_threshold)
            except Exception:  # noqa: BLE001 - statistics are optional, never fatal
                stderr, corr = {}, []
        if problem.messages:
            message = message + " (" + "; ".join(problem.messages) + ")"
        per_channel = per_channel or {}
        named = list(zip(problem.names, problem.recordings, strict=True))
        if status.usable and problem.channels:
            found = speaker_profiles(proposal, named, problem.channels, self.speakers)
            proposal.speakers = {**self.seed.speakers, **{
                spk: {**self.seed.speakers.get(spk, {}), **prof}
                for spk, prof in found.items()}}
        offsets = (_offsets(proposal, named, problem.channels)
                   if problem.batched.adapt.any() else {})
        return RefineResult(
            seed=self.seed, proposal=proposal, before=self.before,
            after=errors_on(proposal, named, options.channels), at_bound=at_bound,
            unmoved=unmoved, stderr=stderr, correlations=corr,
            n_evals=int(sol.n_evals.sum()) if sol is not None else 0,
            n_jac=int(sol.n_jac.sum()) if sol is not None else 0,
            n_iter=int(sol.n_iter.max()) if sol is not None and sol.n_iter.size else 0,
            elapsed_s=time.perf_counter() - self.t0, status=status, message=message,
            random_seed=options.random_seed, options=options, free=problem.free,
            bound_side=side,
            cost_before=(float(np.sum(sol.cost0[:: options.n_starts])) if sol is not None
                         else math.nan),
            cost_after=(float(sum(pc["cost"] for pc in per_channel.values())) if per_channel
                        else math.nan),
            per_channel=per_channel, backend=self.backend,
            validation_before=self.validation_before,
            validation_after=errors_on(proposal, self.validation, options.channels),
            offsets=offsets, kept_seed=kept,
            statistics=channel_statistics(
                problem, options,
                residual_noise(problem, sol, keep_set=False) if sol is not None
                and status.usable else None),
        )

    def _guard(self, proposal: Preset) -> dict[str, tuple[float, float]]:
        """With ``options.guard_validation``: every channel whose pooled validation RMSE the
        proposal raises goes back to the seed's values (in place). Returns those channels
        with their validation RMSE (seed, proposal)."""
        if not (self.options.guard_validation and self.validation):
            return {}
        after = errors_on(proposal, self.validation, self.options.channels)
        kept = {}
        for c, params in zip(self.problem.channels, self.problem.params, strict=True):
            worse = worse_on_validation(self.validation_before, after, c)
            if worse is None:
                continue
            kept[c] = worse
            for p in params:
                for ph in p.phonemes:
                    proposal.set(ph, c, p.name, self.seed.get(ph, c, p.name))
        return kept


def worse_on_validation(before: dict[str, dict[str, ErrorStats]],
                        after: dict[str, dict[str, ErrorStats]], channel: str
                        ) -> tuple[float, float] | None:
    """The pooled validation RMSE of ``channel`` before and after (mm) if the proposal
    raised it (the validation guard then keeps the seed there), else None. ``before``,
    ``after``: :func:`errors_on` tables."""
    b = metrics.pooled_errors(per[channel] for per in before.values() if channel in per)
    a = metrics.pooled_errors(per[channel] for per in after.values() if channel in per)
    if b is None or a is None or not a.rmse_mm > b.rmse_mm:
        return None
    return b.rmse_mm, a.rmse_mm


def _offsets(preset: Preset, named: Sequence[tuple[str, Recording]], channels: Sequence[str]
             ) -> dict[str, dict[str, float]]:
    """Each recording's offset per channel (mm): its mean of data minus model, the offset a
    speaker-adaptive fit gives it."""
    out: dict[str, dict[str, float]] = {}
    for nm, r in named:
        for c in channels:
            if c in r.channels:
                d = np.asarray(r.channels[c], float) - metrics.predicted_channel(preset, r, c)
                if np.isfinite(d).any():
                    out.setdefault(nm, {})[c] = float(np.nanmean(d))
    return out


def errors_on(preset: Preset, named: Sequence[tuple[str, Recording]], channels: Sequence[str]
            ) -> dict[str, dict[str, ErrorStats]]:
    return {nm: metrics.recording_errors(preset, r, [c for c in channels if c in r.channels])
            for nm, r in named}
