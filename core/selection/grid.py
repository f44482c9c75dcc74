"""The selection's candidates and rules: what may move under which prior (:class:`Candidate`,
:data:`GRID`), the path a grid is fitted along (:func:`start_of`), the folds
(:func:`folds`), and the choice (:func:`choose`)."""

from __future__ import annotations

import math
from collections.abc import Callable, Sequence
from dataclasses import dataclass, replace
from typing import Any

import numpy as np

from ..bounds import WILDCARD, ParamBound
from ..recording import Recording, is_rest
from ..session import Session

#: parameters a candidate frees when it says "targets only" / "targets and dominance" /
#: "targets, dominance and resistance"
TARGETS = ("T",)
DOMINANCE = ("T", "q_bw", "q_fw", "c_bw", "c_fw")
RESISTANCE = (*DOMINANCE, "k_R")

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
        what = {TARGETS: "T", DOMINANCE: "T+q+c", RESISTANCE: "T+q+c+k_R"}.get(
            self.free, "+".join(self.free))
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
#: from strong to weak, and last with the resistance coefficients k_R as well. The prior's
#: strengths are in frames' worth of evidence per parameter moved by its trust half-width:
#: 10^4 holds a parameter within a few hundredths of its trust box of the seed on a few
#: sentences; 10 lets a few hundred tokens decide. The dominance stops at 10^2: on a hundred
#: utterances of a known truth (bench/learning_curve.py) 10 was never chosen, and took the
#: most iterations of all.
GRID: tuple[Candidate, ...] = (
    Candidate(1e4, "phoneme", TARGETS),
    *(Candidate(1e2, "shift", TARGETS, level) for level in ("kind", "broad")),
    *(Candidate(lam, "phoneme", TARGETS) for lam in (1e3, 1e2, 10.0)),
    *(Candidate(lam, "phoneme", DOMINANCE) for lam in (1e3, 1e2)),
    Candidate(1e2, "phoneme", RESISTANCE),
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
#: iteration cap. The cost is the squared residuals over the noise variance (about half the
#: frames at the minimum) plus the prior's: a relative decrease of 1e-5 changes the
#: residuals' mean square by about as much, three orders below the 2 % (:data:`MARGIN`) a
#: choice needs; and each candidate goes on from the one before, so that the last digits of
#: a cost decide nothing (100 synthetic utterances, bench/corpus_scale.py: against 1e-6 the
#: same choices, every cross-validated RMSE within 3e-4 mm, a third less time)
FTOL = 1e-5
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

def bounds_for(session: Session, free: tuple[str, ...]
               ) -> Callable[[str, str, str], ParamBound]:
    """The session's bounds (ranges and trust boxes) with the parameters named in ``free``
    free and the others fixed: the selection decides which kinds of parameter move. What
    the session says of one phoneme (an entry naming it) stands, and so do the rest class's
    target (the rest value) and resistance (a pause blocks coarticulation) unless the
    session frees them."""
    def bound(phoneme: str, channel: str, name: str) -> ParamBound:
        b = session.bound(phoneme, channel, name)
        if name not in free:
            return replace(b, free=False) if b.free else b
        own = ((phoneme, channel, name) in session.bounds
               or (phoneme, WILDCARD, name) in session.bounds)
        if b.free or own or (name in ("T", "k_R") and is_rest(phoneme)):
            return b
        return replace(b, free=True)

    return bound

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
