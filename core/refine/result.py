"""The outcome of a refinement and its statistics: at a bound, unmoved, standard errors,
correlations."""

from __future__ import annotations

import json
import math
from dataclasses import dataclass, field
from typing import Any

import numpy as np

from ..history import HistoryEntry, now_iso
from ..metrics import ErrorStats
from ..options import RefineOptions
from ..preset import Preset
from ..solvers import Solution, Status
from .params import FreeParam, ParamKey
from .problem import Problem

#: which edge a parameter ended on (:attr:`RefineResult.bound_side`)
BOUND_SIDES: tuple[str, ...] = ("lower", "upper", "trust_lower", "trust_upper")


@dataclass
class RefineResult:
    """The outcome of :func:`core.refine.refine`. ``proposal`` is a new preset; ``seed`` a
    copy of the input.

    ``before`` / ``after``: ``{recording name: {channel: ErrorStats}}`` (mm) for the seed and
    the proposal. ``at_bound``: free parameters that ended on a bound or on the edge of their
    trust box (``bound_side`` says which, one of :data:`BOUND_SIDES`). ``unmoved``: free
    parameters that did not change. ``stderr``: standard errors (parameter unit) from the
    Jacobian at the proposal (NaN where not determined). ``correlations``: pairs with |r| >=
    the threshold, strongest first. ``status``: a :class:`core.solvers.Status` (when it is
    not usable the proposal equals the seed). ``per_channel``: cost and status of each fitted
    channel. ``statistics``: per channel what the fit assumed and found
    (:func:`channel_statistics`; a selection adds its cross-validated error).
    """

    seed: Preset
    proposal: Preset
    before: dict[str, dict[str, ErrorStats]]
    after: dict[str, dict[str, ErrorStats]]
    at_bound: list[ParamKey]
    unmoved: list[ParamKey]
    stderr: dict[ParamKey, float]
    correlations: list[tuple[ParamKey, ParamKey, float]]
    n_evals: int
    n_jac: int
    n_iter: int
    elapsed_s: float
    status: Status
    message: str
    random_seed: int
    options: RefineOptions
    free: list[ParamKey] = field(default_factory=list)
    bound_side: dict[ParamKey, str] = field(default_factory=dict)
    cost_before: float = math.nan
    cost_after: float = math.nan
    per_channel: dict[str, dict[str, Any]] = field(default_factory=dict)
    backend: str = "jaxopt"
    validation_before: dict[str, dict[str, ErrorStats]] = field(default_factory=dict)
    validation_after: dict[str, dict[str, ErrorStats]] = field(default_factory=dict)
    offsets: dict[str, dict[str, float]] = field(default_factory=dict)
    selection: dict[str, Any] = field(default_factory=dict)
    kept_seed: dict[str, tuple[float, float]] = field(default_factory=dict)
    statistics: dict[str, dict[str, Any]] = field(default_factory=dict)

    @property
    def ok(self) -> bool:
        """True if the proposal is a usable fit (converged, or stopped by a cap or cancel)."""
        return self.status.usable

    def history_entry(self, accepted: bool | None = None) -> HistoryEntry:
        """This result as a session history entry (not yet decided unless ``accepted``)."""
        def errs(d):
            return {r: {c: e.to_json() for c, e in chs.items()} for r, chs in d.items()}

        opts = self.options.to_json()
        opts["n_evals"] = self.n_evals
        opts["elapsed_s"] = round(self.elapsed_s, 3)
        return HistoryEntry(
            id="", time=now_iso(), channels=list(self.options.channels), options=opts,
            seed=self.seed.to_json(), proposal=self.proposal.to_json(),
            before=errs(self.before), after=errs(self.after), accepted=accepted,
            status=self.status.value, message=self.message, random_seed=self.random_seed,
            validation_before=errs(self.validation_before),
            validation_after=errs(self.validation_after),
            selection=json.loads(json.dumps(self.selection)),
            kept_seed={c: list(v) for c, v in self.kept_seed.items()},
            statistics=json.loads(json.dumps(self.statistics)),
        )


def channel_statistics(problem: Problem, options: RefineOptions,
                       residual_sd: np.ndarray | None = None) -> dict[str, dict[str, Any]]:
    """Per fitted channel what a fit assumed and found, as JSON-ready values:

    ``noise_mm`` the noise sd the data were weighed by and ``noise`` how it came (``"set"``
    by the user, or ``"estimated"`` from the residuals); ``residual_sd_mm`` the sd the fit's
    residuals left (over the frames less the free parameters) and ``reduced_chi2`` its
    square over the noise's (about 1 when the noise is right); ``prior_frames`` the prior's
    strength in frames' worth of evidence (moving a parameter by its trust half-width costs
    as much as that many frames each one noise sd off); ``frames`` the frames fitted;
    ``free`` the free parameters; ``tokens`` the tokens of each phoneme; ``sparse`` each
    phoneme with fewer than ``min_tokens``, and where its values come from instead."""
    out: dict[str, dict[str, Any]] = {}
    for c, ch in enumerate(problem.channels):
        noise = float(problem.noise[c]) if len(problem.noise) else math.nan
        sd = None if residual_sd is None else float(residual_sd[c])
        given = bool(problem.noise_set[c]) if problem.noise_set else False
        out[ch] = {
            "noise_mm": _round(noise), "noise": "set" if given else "estimated",
            "residual_sd_mm": None if sd is None else _round(sd),
            "reduced_chi2": None if sd is None or not noise > 0 else _round((sd / noise) ** 2),
            "prior_frames": options.reg_lambda, "frames": int(problem.n_data[c]),
            "free": len(problem.params[c]), "min_tokens": options.min_tokens,
            "tokens": dict(sorted(problem.tokens[c].items())) if problem.tokens else {},
            "sparse": dict(sorted(problem.sparse[c].items())) if problem.sparse else {},
        }
    return out


def _round(v: float) -> float | None:
    return round(v, 6) if math.isfinite(v) else None


def where_they_ended(params: list[FreeParam], seed: Preset, proposal: Preset, usable: bool
                     ) -> tuple[list[ParamKey], list[ParamKey], dict[ParamKey, str]]:
    """(unmoved, at_bound, bound_side) of the free parameters; a trust edge that coincides
    with a bound counts as the bound. Only ``unmoved`` when the fit is not ``usable``."""
    unmoved, at_bound, side = [], [], {}
    for p in params:
        k = p.key
        v0, v1 = seed.get(*k), proposal.get(*k)
        tol = p.tolerance()
        if abs(v1 - v0) <= tol:
            unmoved.append(k)
        if not usable:
            continue
        if p.offsets:  # a class shift: its own coordinate against its box
            name = _shift_edge(p, p.to_internal(v1) - p.offsets[0])
            if name:
                side[k] = name
                at_bound.append(k)
            continue
        edges = (("lower", p.lower), ("upper", p.upper), ("trust_lower", p.trust_lower),
                 ("trust_upper", p.trust_upper))
        for name, edge in edges:
            if abs(v1 - edge) > tol or k in side:
                continue
            if name == "trust_lower" and abs(edge - p.lower) <= tol:
                continue
            if name == "trust_upper" and abs(edge - p.upper) <= tol:
                continue
            side[k] = name
            at_bound.append(k)
    return unmoved, at_bound, side


def _shift_edge(p: FreeParam, g: float) -> str:
    """Which edge of its box a class shift ``p`` ended on at internal coordinate ``g``
    (``""``: none): a bound where the box edge is where a member reaches its bound."""
    tol = 1e-6 * max(p.box[1] - p.box[0], 1e-12)
    lo = (p.to_internal(p.lower) - min(p.offsets) if p.lower > 0 or not p.log_scale
          else -math.inf)
    hi = p.to_internal(p.upper) - max(p.offsets)
    if abs(g - p.box[0]) <= tol:
        return "lower" if abs(p.box[0] - lo) <= tol else "trust_lower"
    if abs(g - p.box[1]) <= tol:
        return "upper" if abs(p.box[1] - hi) <= tol else "trust_upper"
    return ""


def statistics(problem: Problem, sol: Solution, rows: np.ndarray, g_best: np.ndarray,
               at_bound: set[ParamKey], threshold: float
               ) -> tuple[dict[ParamKey, float], list[tuple[ParamKey, ParamKey, float]]]:
    """Standard errors and strong correlations from the data Jacobian at the proposal.

    ``rows``: the batch row of each channel's best start. cov = s^2 (J^T J)^-1 over the free
    parameters not on a bound, s^2 = SSR / (n - p); J in mm per parameter unit.
    """
    stderr: dict[ParamKey, float] = {}
    corr: list[tuple[ParamKey, ParamKey, float]] = []
    if sol.jac is None or sol.residual is None:
        return stderr, corr
    for c, keys in enumerate(problem.keys):
        if not keys:
            continue
        for k in keys:
            stderr[k] = math.nan
        w = float(problem.batched.wdata[c])
        n_rows = sol.jac.shape[1] - problem.n_params
        J = sol.jac[rows[c], :n_rows, : len(keys)] / w  # mm per internal unit
        r = sol.residual[rows[c], :n_rows] / w
        g = g_best[c, : len(keys)]
        islog = problem.batched.islog[c, : len(keys)]
        J = J / np.where(islog, np.exp(g), 1.0)[None, :]  # mm per parameter unit
        use = [i for i, k in enumerate(keys)
               if k not in at_bound and np.all(np.isfinite(J[:, i])) and np.any(J[:, i] != 0)]
        dof = int(problem.n_data[c]) - len(use)
        if not use or dof <= 0:
            continue
        s2 = float(r @ r) / dof
        A = J[:, use]
        try:
            cov = s2 * np.linalg.pinv(A.T @ A, rcond=1e-12, hermitian=True)
        except np.linalg.LinAlgError:
            continue
        d = np.sqrt(np.clip(np.diag(cov), 0.0, None))
        for j, i in enumerate(use):
            stderr[keys[i]] = float(d[j]) if d[j] > 0 else math.nan
        with np.errstate(invalid="ignore", divide="ignore"):
            R = cov / np.outer(d, d)
        for a in range(len(use)):
            for bb in range(a + 1, len(use)):
                v = R[a, bb]
                if math.isfinite(v) and abs(v) >= threshold:
                    corr.append((keys[use[a]], keys[use[bb]], float(v)))
    corr.sort(key=lambda t: -abs(t[2]))
    return stderr, corr
