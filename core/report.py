"""Reports of refinements, rendered once for every front end (after lmfit's ``fit_report``).

The command line prints :func:`fit_report`; the window shows :func:`error_rows` in its
proposal table, :func:`warning_rows` in its warnings table, and :func:`history_line` /
:func:`history_details` in its history. All numbers come from :mod:`core.metrics`; this
module only arranges and words them.
"""

from __future__ import annotations

import math
from collections.abc import Mapping
from dataclasses import dataclass
from typing import TYPE_CHECKING, Any

from . import units
from .history import HistoryEntry
from .metrics import ErrorStats
from .metrics import pooled_errors as pooled
from .params import PARAM_SPECS

if TYPE_CHECKING:  # jax is loaded only when a refinement runs
    from .refine import RefineResult

#: the recording column of a channel's pooled row
POOLED = "all (pooled)"

#: the two parts a refinement is judged on
FIT_PART, VALIDATION_PART = "fit", "validation"

ErrorTable = Mapping[str, Mapping[str, ErrorStats]]


@dataclass(frozen=True)
class ErrorRow:
    """One row of a proposal's error table: a channel on one recording (or pooled over the
    recordings, :data:`POOLED`), on the fitted frames or on the validation frames, before and
    after the refinement."""

    channel: str
    recording: str
    part: str
    before: ErrorStats | None
    after: ErrorStats | None

    @property
    def worse(self) -> bool:
        """True if the proposal's RMSE is higher than the seed's."""
        return (self.before is not None and self.after is not None
                and self.after.rmse_mm > self.before.rmse_mm)


@dataclass(frozen=True)
class WarningRow:
    """Something a user should look at in a proposal: the parameter (``B/LO/q_bw``), what
    happened, its value, and the bound involved (None where there is none)."""

    parameter: str
    what: str
    value: float
    bound: float | None

    def text(self, v: float | None) -> str:
        """``v`` (the value or the bound) in the unit it is shown in: ``500 ms``."""
        if v is None:
            return ""
        name = self.parameter.rsplit("/", 1)[-1]
        if name not in PARAM_SPECS:
            return f"{v:.4g}"
        u = units.unit(name)
        return units.number_text(name, v) + (f" {u}" if u else "")


def _channels(*tables: ErrorTable) -> list[str]:
    return list(dict.fromkeys(c for t in tables for per in t.values() for c in per))


def _part_rows(part: str, before: ErrorTable, after: ErrorTable) -> dict[str, list[ErrorRow]]:
    rows: dict[str, list[ErrorRow]] = {}
    for ch in _channels(before, after):
        recs = [r for r in dict.fromkeys([*before, *after])
                if ch in before.get(r, {}) or ch in after.get(r, {})]
        out = []
        if len(recs) > 1:
            out.append(ErrorRow(ch, POOLED, part,
                                pooled(before[r][ch] for r in recs if ch in before.get(r, {})),
                                pooled(after[r][ch] for r in recs if ch in after.get(r, {}))))
        out += [ErrorRow(ch, r, part, before.get(r, {}).get(ch), after.get(r, {}).get(ch))
                for r in recs]
        rows[ch] = out
    return rows


def error_rows(result: RefineResult | HistoryEntry) -> list[ErrorRow]:
    """Per fitted channel: the pooled row (with several recordings) and one row per
    recording, first on the fitted frames, then on the validation frames."""
    fit = _part_rows(FIT_PART, _table(result, "before"), _table(result, "after"))
    val = _part_rows(VALIDATION_PART, _table(result, "validation_before"),
                     _table(result, "validation_after"))
    return [row for ch in dict.fromkeys([*fit, *val])
            for row in [*fit.get(ch, []), *val.get(ch, [])]]


def _table(source: RefineResult | HistoryEntry, which: str
           ) -> dict[str, dict[str, ErrorStats]]:
    table = {"before": source.before, "after": source.after,
             "validation_before": source.validation_before,
             "validation_after": source.validation_after}[which]
    if isinstance(source, HistoryEntry):  # stored as JSON
        return {r: {c: ErrorStats.from_json(e) for c, e in per.items()}
                for r, per in table.items()}
    return table


def channel_summary(result: RefineResult | HistoryEntry, part: str
                    ) -> dict[str, tuple[float, float]]:
    """Per channel (RMSE before, RMSE after), pooled over the recordings of ``part``."""
    out = {}
    for row in error_rows(result):
        if row.part != part or row.before is None or row.after is None:
            continue
        if row.recording == POOLED or row.channel not in out:
            out[row.channel] = (row.before.rmse_mm, row.after.rmse_mm)
    return out


def overfitting(result: RefineResult | HistoryEntry) -> dict[str, str]:
    """The channels whose fit error fell while their validation error rose, each with its
    verdict in plain words: ``"LO overfits: validation RMSE 2.90 → 3.60 mm"`` (and ``"...;
    kept at the seed"`` for a channel the validation guard took back)."""
    fit = channel_summary(result, FIT_PART)
    val = channel_summary(result, VALIDATION_PART)
    out = {ch: f"{ch} overfits: validation RMSE {vb:.2f} → {va:.2f} mm; kept at the seed"
           for ch, (vb, va) in result.kept_seed.items()}
    for ch, (vb, va) in val.items():
        fb, fa = fit.get(ch, (math.nan, math.nan))
        if va > vb and not fa > fb:
            out.setdefault(ch, f"{ch} overfits: validation RMSE {vb:.2f} → {va:.2f} mm "
                               f"(fit {fb:.2f} → {fa:.2f} mm)")
    return out


def overfit_verdicts(result: RefineResult | HistoryEntry) -> list[str]:
    """The verdicts of :func:`overfitting`, one line each."""
    return list(overfitting(result).values())


def warning_rows(result: RefineResult) -> list[WarningRow]:
    """Parameters at a bound or trust edge, strongly correlated pairs, parameters that did
    not move."""
    rows: list[WarningRow] = []
    for key in result.at_bound:
        side = result.bound_side.get(key, "")
        value = result.proposal.get(*key)
        rows.append(WarningRow("/".join(key), f"at its {side.replace('_', ' ')} bound",
                               value, value))
    for a, b, r in result.correlations:
        rows.append(WarningRow("/".join(a), f"correlated with {'/'.join(b)} (r = {r:+.2f})",
                               result.proposal.get(*a), None))
    for key in result.unmoved:
        rows.append(WarningRow("/".join(key), "did not move", result.proposal.get(*key), None))
    return rows


def _mm(v: float | None, width: int = 7) -> str:
    return f"{'-':>{width}}" if v is None or not math.isfinite(v) else f"{v:{width}.3f}"


def _cells(e: ErrorStats | None) -> tuple[float | None, ...]:
    """(RMSE, MAE, r, baseline, adapted RMSE) of a figure, None where there is none."""
    if e is None:
        return (None,) * 5
    return (e.rmse_mm, e.mae_mm, e.corr, e.baseline_rmse_mm,
            None if e.adapted is None else e.adapted.rmse_mm)


def error_table_text(rows: list[ErrorRow]) -> list[str]:
    """The error rows as aligned text: RMSE before and after, then the proposal's MAE, r,
    rest baseline and adapted RMSE (mm)."""
    w = max([len(r.recording) for r in rows] + [9])
    lines = [f"{'recording':<{w}}  ch    part        RMSE before  RMSE after  MAE after"
             f"       r  baseline  adapted   (mm)"]
    for r in rows:
        rmse, mae, corr, base, adapted = _cells(r.after)
        lines.append(
            f"{r.recording:<{w}}  {r.channel:<4}  {r.part:<10}  {_mm(_cells(r.before)[0], 11)}"
            f"  {_mm(rmse, 10)}  {_mm(mae, 9)}  {_mm(corr, 6)}  {_mm(base, 8)}"
            f"  {_mm(adapted, 7)}" + ("   worse" if r.worse and r.part == VALIDATION_PART
                                      else ""))
    return lines


def fit_report(result: RefineResult, title: str = "") -> str:
    """Everything worth knowing about a refinement, as text."""
    lines = []
    if title:
        lines.append(f"{title}: {len(result.free)} free parameters"
                     + (" in what it kept" if result.selection else "")
                     + f", channels {' '.join(result.options.channels)}, backend "
                     f"{result.backend}")
    lines += ["decision: " + line for line in decision_lines(result)]
    lines += error_table_text(error_rows(result))
    lines += overfit_verdicts(result)
    lines.append(f"status: {result.status.value}: {result.message}")
    lines.append(f"{result.n_evals} residual and {result.n_jac} Jacobian evaluations in "
                 f"{result.elapsed_s:.2f} s")
    if result.selection:
        lines += selection_text(result.selection)
    lines += statistics_text(result.statistics)
    warnings = warning_rows(result)
    if warnings:
        lines.append(f"look at ({len(warnings)}):")
        lines += [f"  {w.parameter}: {w.what} ({w.text(w.value)})" for w in warnings[:25]]
        if len(warnings) > 25:
            lines.append(f"  ... and {len(warnings) - 25} more")
    return "\n".join(lines)


def selection_text(selection: Mapping[str, Any]) -> list[str]:
    """The model selection in words: how it was judged, and per candidate its
    cross-validated RMSE per channel, the seed's first; then what each channel kept."""
    if selection.get("method") == "none":
        return [f"model selection: {selection.get('why', 'nothing to cross-validate on')}"]
    cands = selection.get("candidates", [])
    seed = selection.get("seed_cv_rmse_mm", {})
    chans = list(seed)
    w = max([len(c["label"]) for c in cands] + [10])
    lines = [f"model selection: cross-validated over {selection.get('folds')} folds of "
             f"{selection.get('n_groups')} {selection.get('groups', 'utterance')}s "
             "(RMSE on the held-out folds, mm; ± the sd over folds):",
             f"  {'candidate':<{w}}  " + "  ".join(f"{c:>13}" for c in chans) + "    time"]
    lines.append(f"  {'seed':<{w}}  " + "  ".join(f"{_mm(seed.get(c), 6)}       "
                                                  for c in chans))
    for c in cands:
        v, sd = c.get("cv_rmse_mm", {}), c.get("cv_sd_mm", {})
        lines.append(f"  {c['label']:<{w}}  "
                     + "  ".join(f"{_mm(v.get(ch), 6)} ±{_mm(sd.get(ch), 5)}" for ch in chans)
                     + f"  {c['elapsed_s']:5.1f} s")
    chosen = selection.get("chosen", {})
    lines.append("  kept: " + ", ".join(f"{c} {chosen[c]}" for c in chosen))
    return lines


def statistics_text(statistics: Mapping[str, Mapping[str, Any]], tokens: int = 12
                    ) -> list[str]:
    """Per channel, what a fit assumed and found (:attr:`RefineResult.statistics`): the
    noise, the prior, the frames, the cross-validated error, the tokens per phoneme (the
    ``tokens`` commonest, then how many more) and the sparse phonemes."""
    lines = []
    for ch, st in statistics.items():
        noise = st.get("noise_mm")
        head = (f"{ch}: noise sd {_mm(noise, 0).strip()} mm ({st.get('noise', '?')})"
                if noise is not None else f"{ch}:")
        if st.get("reduced_chi2") is not None:
            head += f", residual sd {st['residual_sd_mm']:.3f} mm"
        head += (f"; prior {st.get('prior_frames', 0):g} frames' worth per trust half-width, "
                 f"against {st.get('frames', 0)} frames and {st.get('free', 0)} free "
                 "parameters")
        lines.append(head)
        if st.get("cv_rmse_mm") is not None:
            sd = st.get("cv_sd_mm")
            lines.append(f"  expected error on new speech: {st['cv_rmse_mm']:.3f}"
                         + (f" ± {sd:.3f}" if sd is not None else "")
                         + f" mm (cross-validated, {st.get('folds')} folds; kept "
                         f"{st.get('chosen')})")
        elif st.get("cv"):
            lines.append(f"  expected error on new speech: unknown ({st['cv']})")
        toks = st.get("tokens", {})
        if toks:
            common = sorted(toks.items(), key=lambda kv: (-kv[1], kv[0]))
            text = ", ".join(f"{ph} {n}" for ph, n in common[:tokens])
            if len(common) > tokens:
                text += f", and {len(common) - tokens} more"
            lines.append(f"  tokens: {text}")
        sparse = st.get("sparse", {})
        if sparse:
            groups: dict[str, list[str]] = {}
            for ph, where in sparse.items():
                groups.setdefault(where, []).append(f"{ph} ({toks.get(ph, 0)})")
            lines.append(f"  fewer than {st.get('min_tokens', '?')} tokens: " + "; ".join(
                f"{', '.join(v)} {'kept at the seed' if k == 'seed' else 'move ' + k}"
                for k, v in groups.items()))
    return lines


def decision_lines(result: RefineResult | HistoryEntry) -> list[str]:
    """One line per fitted channel saying in words what the refinement decided and why: the
    values it keeps (a selection: the candidate, with the error to expect on new speech,
    cross-validated, with its spread over the folds, beside the seed's; a plain refinement:
    the proposal, with what the validation parts found), or that the seed was kept and why
    (the validation guard, no candidate better than the seed, too few utterances)."""
    sel = result.selection or {}
    cv_run = sel.get("method") == "cross-validation"
    fit = channel_summary(result, FIT_PART)
    val = channel_summary(result, VALIDATION_PART)
    lines = []
    for ch, st in result.statistics.items():
        if ch in result.kept_seed:
            vb, va = result.kept_seed[ch]
            what = "its choice" if cv_run else "the proposal"
            line = (f"{ch}: kept the seed: {what} raised the validation RMSE {vb:.2f} \u2192 "
                    f"{va:.2f} mm (the validation guard)")
        elif sel.get("method") == "none":
            line = f"{ch}: {sel.get('why')}"
        elif cv_run:
            chosen = st.get("chosen")
            line = (f"{ch}: kept the seed: no candidate beat it fold by fold" if chosen == "seed"
                    else f"{ch}: kept {chosen}")
            cv, sd = st.get("cv_rmse_mm"), st.get("cv_sd_mm")
            seed = sel.get("seed_cv_rmse_mm", {}).get(ch)
            if cv is not None:
                line += (f"; {cv:.2f}" + (f" \u00b1 {sd:.2f}" if sd is not None else "")
                         + " mm expected on new speech")
                if seed is not None and chosen != "seed":
                    line += f" (seed {seed:.2f})"
        else:
            line = f"{ch}: {_judged(fit.get(ch), val.get(ch))}"
        lines.append(line)
    if cv_run:
        lines.append(f"({sel.get('folds')}-fold cross-validation over {sel.get('n_groups')} "
                     f"{sel.get('groups', 'utterance')}s; refitted on all of them)")
    return lines


def _judged(fit: tuple[float, float] | None, val: tuple[float, float] | None) -> str:
    """What a plain refinement proposes on one channel, in words, with the pooled RMSE
    (before, after) on the fit and the validation parts."""
    on_fit = "" if fit is None else f"fit RMSE {fit[0]:.2f} \u2192 {fit[1]:.2f} mm"
    if val is None:
        return ("the proposal" + (f" ({on_fit})" if on_fit else "")
                + "; no validation part judges it")
    vb, va = val
    before, after = f"{vb:.2f}", f"{va:.2f}"  # as shown: 1.14 -> 1.14 is not "better"
    verdict = ("as good on the validation parts" if before == after else
               "better on the validation parts" if va < vb else
               "worse on the validation parts" + (
                   ", it overfits" if fit is not None and not fit[1] > fit[0] else ""))
    return (f"the proposal, {verdict}: validation RMSE {vb:.2f} \u2192 {va:.2f} mm"
            + (f" ({on_fit})" if on_fit else ""))


def evidence_line(st: Mapping[str, Any]) -> str:
    """What one channel's fit had to go on: the noise, the prior, the frames, and how many
    phonemes got values of their own, moved with their class, or kept the seed."""
    toks, sparse = st.get("tokens", {}), st.get("sparse", {})
    n_seed = sum(1 for v in sparse.values() if v == "seed")
    noise = st.get("noise_mm")
    return (f"noise {'-' if noise is None else f'{noise:.2f}'} mm ({st.get('noise')}), "
            f"prior {st.get('prior_frames', 0):g} frames' worth, {st.get('frames', 0)} "
            f"frames; {len(toks) - len(sparse)} phonemes with values of their own, "
            f"{len(sparse) - n_seed} moved with their class, {n_seed} kept at the seed "
            f"(fewer than {st.get('min_tokens')} tokens)")


def summary_line(result: RefineResult) -> str:
    """One line for the window when a proposal arrives (the window shows the overfit
    verdicts, :func:`overfit_verdicts`, on a line of their own)."""
    bits = [f"Proposal ready ({result.status.value})", f"{result.n_evals} evaluations",
            f"{result.elapsed_s:.1f} s", f"random seed {result.random_seed}"]
    if not result.ok:
        return ", ".join(bits) + ". Nothing usable was found: see the message below."
    line = ", ".join(bits) + ". The dashed purple curve is the proposal: Accept or Reject."
    rose = [ch for ch, (before, after) in channel_summary(result, FIT_PART).items()
            if after > before and ch not in result.kept_seed]
    if result.offsets and rose:
        line += (f" The fit's raw RMSE rose on {', '.join(rose)}: it fits each recording's "
                 "offset along (speaker adaptation) and lowers the error after it (the "
                 "adapted column), not the raw one.")
    return line


def progress_line(info: Mapping[str, Any]) -> str:
    """One line for a progress report of :func:`core.refine.refine` or the selection."""
    parts = []
    if "stage" in info:
        parts.append(str(info["stage"]))
    if "candidate" in info:
        parts.append(f"candidate {info['candidate']} of {info['of']} ({info['label']})")
    if "iteration" in info:
        parts.append(f"iteration {info['iteration']}")
    if "n_evals" in info:
        parts.append(f"{info['n_evals']} evaluations")
    if info.get("best_cost") is not None:
        parts.append(f"cost {info['best_cost']:.4g}")
    return ", ".join(parts)


def progress_steps(info: Mapping[str, Any], max_iter: int) -> tuple[int, int, str] | None:
    """(done, of, what) for a progress bar from a report of the refinement or the
    selection: the selection's candidates' fits done of all its folds' and its refit's
    (``"fits"``), else a solve's iterations of ``max_iter`` (``"iterations"``); None for a
    report with neither."""
    if "done" in info and "total" in info:
        return int(info["done"]), max(int(info["total"]), 1), "fits"
    if "iteration" in info:
        return int(info["iteration"]), max(max_iter, 1), "iterations"
    return None


def _when(entry: HistoryEntry) -> str:
    when = entry.time.replace("T", " ").replace("+00:00", " UTC")
    head, sep, zone = when.partition(" UTC")
    if head.count(":") == 2:  # to the minute
        head = head.rsplit(":", 1)[0]
    return head + sep + zone


def history_line(entry: HistoryEntry) -> str:
    """One short line per history entry: the decision, the channels' RMSE before → after on
    the fit (and validation) frames, when."""
    mark = ("✓ accepted" if entry.accepted else
            "✗ rejected" if entry.accepted is False else "… undecided")
    fit = channel_summary(entry, FIT_PART)
    val = channel_summary(entry, VALIDATION_PART)
    parts = [f"{ch} {b:.2f}→{a:.2f}" + (f" (val {val[ch][0]:.2f}→{val[ch][1]:.2f})"
                                        if ch in val else "")
             for ch, (b, a) in fit.items()]
    rmse = ("RMSE " + ", ".join(parts) + " mm" if parts
            else f"channels {', '.join(entry.channels)}")
    return "  ".join(b for b in (mark, rmse, _when(entry)) if b)


def history_details(entry: HistoryEntry) -> str:
    """Everything worth knowing about a history entry, for its tooltip."""
    lines = [history_line(entry)]
    if entry.status:
        lines.append(f"status: {entry.status}" + (f" — {entry.message}" if entry.message else ""))
    recs = list(entry.after)
    if recs:
        lines.append("recordings: " + ", ".join(recs))
    shown = [f"{k} {entry.options[k]}" for k in ("backend", "max_iter", "n_starts",
                                                 "reg_lambda", "tie", "n_evals", "elapsed_s")
             if k in entry.options]
    if shown:
        lines.append("options: " + ", ".join(shown))
    lines += overfit_verdicts(entry)
    if entry.selection:
        lines += selection_text(entry.selection)
    lines.append(f"random seed {entry.random_seed}")
    return "\n".join(lines)


__all__ = ["FIT_PART", "POOLED", "VALIDATION_PART", "ErrorRow", "WarningRow",
           "channel_summary", "decision_lines", "error_rows", "error_table_text",
           "evidence_line", "fit_report", "history_details", "history_line",
           "overfit_verdicts", "progress_line", "selection_text", "statistics_text",
           "summary_line", "warning_rows"]
