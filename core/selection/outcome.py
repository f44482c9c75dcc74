"""The outcome of a selection as one :class:`~core.refine.RefineResult`: the chosen
candidates' refits combined channel by channel and judged on validation
(:func:`combined_result`), or the seed kept and why (:func:`seed_kept`)."""

from __future__ import annotations

import threading
import time
from collections.abc import Sequence
from typing import Any

from ..history import now_iso
from ..options import RefineOptions
from ..preset import Preset
from ..refine import (
    ParamKey,
    RefineResult,
    Status,
    channel_statistics,
    errors_on,
    prepare_problem,
    speakers_list,
    worse_on_validation,
)
from ..session import Session
from .grid import Named


def take_channel(target: Preset, source: Preset, channel: str) -> None:
    """``target`` takes ``source``'s values on ``channel`` wherever they differ."""
    for ph in source.phonemes:
        if channel in source.phonemes[ph]:
            for name, v in source.params(ph, channel).items():
                if v != target.get(ph, channel, name):
                    target.set(ph, channel, name, v)


def combined_result(seed: Preset, fit: Sequence[Named], validation: Sequence[Named],
                    options: RefineOptions, results: dict[str, RefineResult],
                    summary: dict[str, Any], t0: float, cancel: threading.Event | None
                    ) -> RefineResult:
    """The selection as one :class:`RefineResult`: per channel the values, bounds, standard
    errors and offsets of its chosen candidate's refit (the seed's where none was chosen),
    judged on ``validation``; with the validation guard a channel the validation finds worse
    goes back to the seed."""
    channels = list(options.channels)
    fitted = dict(results)  # what was fitted, whatever the guard then keeps
    proposal = seed.copy()
    for c, res in results.items():
        take_channel(proposal, res.proposal, c)
    val_before = errors_on(seed, validation, channels)
    val_after = errors_on(proposal, validation, channels)
    kept: dict[str, tuple[float, float]] = {}
    if options.guard_validation and validation:
        for c in list(results):
            worse = worse_on_validation(val_before, val_after, c)
            if worse is not None:
                kept[c] = worse
                take_channel(proposal, seed, c)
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
        statistics=channel_table(fitted, summary, channels),
    )


def channel_table(results: dict[str, RefineResult], summary: dict[str, Any],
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


def too_few(session: Session, seed: Preset, fit: Sequence[Named],
            validation: Sequence[Named], options: RefineOptions, n_groups: int, unit: str,
            speakers: dict[str, str] | None, t0: float, need: int) -> RefineResult:
    """Fewer than :data:`MIN_GROUPS` groups: too few for cross-validation to choose from."""
    why = (f"{n_groups} fit {unit}{'' if n_groups == 1 else 's'}: too few to choose settings "
           f"by cross-validation (it needs at least {max(need, 2)}); the seed is kept")
    return seed_kept(session, seed, fit, validation, options, n_groups, unit, speakers, t0,
                     why, Status.CONVERGED)


def seed_kept(session: Session, seed: Preset, fit: Sequence[Named],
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
