"""How well refined presets predict speech they were not fitted on.

    .venv/bin/python bench/generalise.py [--channels LO LLO JO] [--quick]

Folds over the bundled labelled recordings (HPRC F01, EMU 0020, MOCHA fsew0 001):

* leave one recording out: fit on two, test on the third (another speaker, and for EMU
  another language);
* split halves: fit on the first half of every recording, test on the second halves, and the
  other way round (the same speakers, speech not seen).

Per fold three presets are judged on the test part: the unrefined seed (the demo preset),
the plain refinement (per-phoneme values, lambda = 0, targets and dominance free, no
speaker adaptation, no selection) and the selected refinement (what ``coartic fit --select``
gives with the demo session's settings, :mod:`core.selection`: the settings chosen by
cross-validation over the fold's training recordings, each held out in turn, then refitted
on all of them; with fewer than five recordings to hold out, as here, it keeps the seed).
The row ``forced`` shows why: the same cross-validation made to choose from the two or three
recordings a fold has. Reported per channel: the raw RMSE
(the test recording's own rest), the speaker-adapted RMSE (offset and gain fitted on the
test part, preset frozen), Pearson r, the rest baseline, and each preset's ratio against the
seed; and the time each refinement took.

A fourth row, ``ceiling``, is not a preset anyone could export: the targets refined on the
test part itself (targets only, every phoneme its own however few its tokens, a light pull
of lambda = 1 towards the seed, no offset so that the targets take up the rest's error too).
No preset of that family fitted elsewhere can do better on the test part than this, so it
shows how much of a held-out error is left for model selection to win and how much is the
family's own limit (the dominance, timing and rest of the seed, which the selection keeps).
"""

from __future__ import annotations

import argparse
import math
import sys
import time
from dataclasses import replace
from pathlib import Path

import numpy as np

ROOT = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(ROOT))

from core import metrics  # noqa: E402
from core.options import RefineOptions  # noqa: E402
from core.preset import Preset  # noqa: E402
from core.recording import Recording  # noqa: E402
from core.refine import refine  # noqa: E402
from core.selection import MARGIN, TARGETS, bounds_for, select  # noqa: E402
from core.session import Session, default_bound  # noqa: E402

Part = tuple[str, Recording]

def halves(rec: Recording) -> tuple[Recording, Recording]:
    t = rec.times
    mid = 0.5 * (t[0] + t[-1])
    return rec.masked(t < mid), rec.masked(t >= mid)


def folds(pairs: list[Part]) -> list[tuple[str, list[Part], list[Part]]]:
    out = []
    for i, (name, _) in enumerate(pairs):
        out.append((f"leave out {name}", [p for j, p in enumerate(pairs) if j != i],
                    [pairs[i]]))
    for k, label in ((0, "first"), (1, "second")):
        fit = [(n, halves(r)[k]) for n, r in pairs]
        test = [(n, halves(r)[1 - k]) for n, r in pairs]
        out.append((f"fit {label} halves", fit, test))
    return out


def plain_bounds(session: Session):
    """The session's bounds with the default free parameters (targets, dominance rates and
    exponents) free: what a plain refinement fits."""
    def bound(phoneme: str, channel: str, name: str):
        return replace(session.bound(phoneme, channel, name),
                       free=default_bound(phoneme, channel, name).free)

    return bound


def judge(preset: Preset, parts: list[Part], channels: list[str]
          ) -> list[tuple[str, str, metrics.ErrorStats]]:
    rows = []
    for name, rec in parts:
        errs = metrics.recording_errors(preset, rec, [c for c in channels if c in rec.channels])
        rows += [(name, c, e) for c, e in errs.items() if e.n > 0]
    return rows


def main() -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--channels", nargs="+", default=["LO", "LLO", "JO"])
    ap.add_argument("--margin", type=float, default=MARGIN,
                    help="how much a candidate must beat the seed's cross-validated error "
                         "(relative)")
    ap.add_argument("--min-tokens", type=int,
                    help="the fewest tokens for a phoneme's own values (default: the session's)")
    args = ap.parse_args()
    session = Session.load(ROOT / "sessions" / "demo.json")
    pairs, problems = session.load_all()
    for p in problems:
        print(f"warning: {p}", file=sys.stderr)
    labelled = [(ref.id, rec) for ref, rec in pairs if rec.phones]
    channels = list(args.channels)
    settings = session.settings
    plain = replace(RefineOptions.from_settings(settings, channels), reg_lambda=0.0,
                    tie="phoneme", adapt_offset=False, guard_validation=False)
    product = RefineOptions.from_settings(settings, channels, min_tokens=args.min_tokens)
    ceiling = replace(RefineOptions.from_settings(settings, channels), reg_lambda=1.0,
                      tie="phoneme", adapt_offset=False, guard_validation=False, min_tokens=1)
    results: dict[str, list[tuple[str, str, str, metrics.ErrorStats]]] = {}
    times: dict[str, list[float]] = {"plain": [], "selected": []}
    for label, fit, test in folds(labelled):
        print(f"{label}: fit {', '.join(n for n, _ in fit)}; test "
              f"{', '.join(n for n, _ in test)}", flush=True)
        results.setdefault("seed", []).extend(
            (label, n, c, e) for n, c, e in judge(session.preset, test, channels))
        t0 = time.perf_counter()
        res = refine([r for _, r in fit], session.preset, plain_bounds(session), plain,
                     names=[n for n, _ in fit])
        times["plain"].append(time.perf_counter() - t0)
        results.setdefault("plain", []).extend(
            (label, n, c, e) for n, c, e in judge(res.proposal, test, channels))
        t0 = time.perf_counter()
        sel = select(session, fit, [], product, margin=args.margin)
        times["selected"].append(time.perf_counter() - t0)
        results.setdefault("selected", []).extend(
            (label, n, c, e) for n, c, e in judge(sel.proposal, test, channels))
        forced = select(session, fit, [], product, margin=args.margin, min_groups=2)
        results.setdefault("forced", []).extend(
            (label, n, c, e) for n, c, e in judge(forced.proposal, test, channels))
        for name, rec in test:
            best = refine([rec], session.preset, bounds_for(session, TARGETS), ceiling,
                          names=[name])
            results.setdefault("ceiling", []).extend(
                (label, n, c, e) for n, c, e in judge(best.proposal, [(name, rec)], channels))
        print(f"  plain {times['plain'][-1]:.1f} s, selected {times['selected'][-1]:.1f} s "
              f"(kept: {sel.selection['chosen']}; forced on {len(fit)} folds: "
              f"{forced.selection['chosen']})", flush=True)
    report(results, times, channels)
    return 0


def _mean(v: list[float]) -> float:
    v = [x for x in v if math.isfinite(x)]
    return float(np.mean(v)) if v else math.nan


def report(results, times, channels) -> None:
    seed = {(f, n, c): e for f, n, c, e in results["seed"]}
    print("\nper channel, mean over the test parts of all folds (mm):")
    print(f"{'preset':<9} {'ch':<4} {'raw':>6} {'adapted':>8} {'r':>6} "
          f"{'baseline':>8} {'raw/seed':>9} {'worst':>6}")
    verdict: dict[str, list[tuple[str, float, float, float, float]]] = {}
    for name in ("seed", "plain", "selected", "forced", "ceiling"):
        for ch in channels:
            rows = [(f, n, e) for f, n, c, e in results[name] if c == ch]
            raw = [e.rmse_mm for _, _, e in rows]
            ratio = [e.rmse_mm / seed[(f, n, ch)].rmse_mm for f, n, e in rows]
            adapted = [e.adapted.rmse_mm for _, _, e in rows if e.adapted is not None]
            print(f"{name:<9} {ch:<4} {_mean(raw):6.2f} {_mean(adapted):8.2f} "
                  f"{_mean([e.corr for _, _, e in rows]):6.2f} "
                  f"{_mean([e.baseline_rmse_mm for _, _, e in rows]):8.2f} "
                  f"{_mean(ratio):9.3f} {max(ratio):6.3f}")
            if name in ("selected", "forced", "ceiling"):
                verdict.setdefault(name, []).append(
                    (ch, _mean(ratio), max(ratio), _mean(adapted),
                     _mean([e.corr for _, _, e in rows])))
    items = [(e.rmse_mm / seed[(f, n, c)].rmse_mm, f, n, c, seed[(f, n, c)].rmse_mm, e.rmse_mm)
             for f, n, c, e in results["selected"]]
    print("\nthe selected fit's worst held-out items against the seed (raw RMSE, mm):")
    for ratio, f, n, c, a, b in sorted(items, reverse=True)[:3]:
        print(f"  {f}, {n} {c}: {a:.2f} -> {b:.2f} ({100 * (ratio - 1):+.0f} %)")
    print("\nrefinement time per fold: " + ", ".join(
        f"{k} {_mean(v):.1f} s (max {max(v):.1f} s)" for k, v in times.items() if v))
    print()
    for name, rows in verdict.items():
        gain = 1.0 - _mean([v[1] for v in rows])
        worst = max(v[2] for v in rows)
        lo = [v for v in rows if v[0] == "LO"]
        print(f"{name} vs seed on {', '.join(v[0] for v in rows)}: {100 * gain:+.1f} % "
              f"on average (target >= +15 %), worst item {100 * (worst - 1):+.1f} % "
              f"(target <= +10 %)")
        if lo:
            print(f"{name}, adapted LO RMSE {lo[0][3]:.2f} mm (target <= 2.0), "
                  f"r {lo[0][4]:.2f} (target >= 0.85)")


if __name__ == "__main__":
    sys.exit(main())
