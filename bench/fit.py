"""Refinement benchmark: the bundled HPRC sentence's lip opening, from the demo seed.

    .venv/bin/python bench/fit.py [--naive-max-s S] [--skip-naive] [--skip-demo]
                                  [--demo-repeats N]

One channel (LO), every label free on T, q_bw, q_fw, c_bw, c_fw and k_R (the rest class
keeps its target, the recording's rest value, and its k_R = 1, which ends the resistance
chains at the utterance's edges), the demo session's bounds and the default trust boxes.
Compared on the same data, seed and box:

* ``jaxopt``: core.refine's default backend (Levenberg-Marquardt on a sin bound transform,
  exact Jacobian from one reverse pass), cold (first call in the process: tracing and
  compilation included) and warm (median of 3);
* ``scipy-jax``: core.refine's second backend (scipy least_squares TRF, the same jax
  residuals and Jacobian);
* ``naive``: scipy least_squares TRF with 2-point finite differences on a plain dense numpy
  evaluation of the model (core.model.evaluate with xp=numpy) over the physical parameters:
  what one would write without this module. It runs until its cost reaches jaxopt's final
  cost (so the ratio is at equal cost), its own convergence, or ``--naive-max-s``; its row
  says which.

Cost is half the mean squared error (mm^2) of the data residuals, the same for all. "evals"
counts model evaluations: residual calls (the naive peer's include its finite differences);
"jac" counts exact Jacobians. Then the whole demo session (all recordings, all channels) is
refined with its own settings (no time cap): cold in fresh processes (best of
``--demo-repeats``, all listed), warm in this one, with the mean MAE per channel before and
after. The load average is printed last: the machine may be shared.
"""

from __future__ import annotations

import argparse
import json
import math
import os
import statistics
import subprocess
import sys
import time
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(ROOT))

import numpy as np  # noqa: E402

FREE = ("T", "q_bw", "q_fw", "c_bw", "c_fw", "k_R")
#: the noise sd both the refinement and the naive peer weigh the data by (held, so that
#: their costs compare), and every phoneme its own values however few its tokens
NOISE_MM = 1.0


def bench_bounds(session):
    from core.labels import REST
    from core.session import ParamBound

    def bound(ph, ch, name):
        b = session.bound(ph, ch, name)
        free = name in FREE and not (ph == REST and name in ("T", "k_R"))
        return ParamBound(b.lower, b.upper, free, b.trust)

    return bound


def naive_fit(rec, preset, keys, lo, hi, x0, target, max_s):
    """scipy TRF with 2-point finite differences on the dense numpy model.

    Parameters go straight into per-segment arrays (no preset objects in the loop). Stops at
    its own convergence, when its cost reaches ``target``, or after ``max_s`` seconds;
    returns (seconds, evaluations, cost, x, how it stopped, seconds to reach ``target``).
    """
    from scipy.optimize import least_squares

    from core import metrics, model

    labels = [s.label for s in rec.phones]
    start = np.array([s.start for s in rec.phones])
    end = np.array([s.end for s in rec.phones])
    obs = rec.channels["LO"]
    ok = ~np.isnan(obs)
    y = np.where(ok, obs, 0.0)
    rest = rec.rest["LO"]
    rate = metrics.recording_rate(rec, preset)
    base = preset.segment_params(labels, "LO", rate)
    phon = preset.label_map.map_all(labels)
    where = [(k.name, np.array([i for i, p in enumerate(phon) if p == k.phoneme])) for k in keys]
    w = 1.0 / NOISE_MM
    count = [0]
    best = {"cost": math.inf, "t_target": None}
    t0 = time.perf_counter()

    def fun(x):
        count[0] += 1
        p = {n: v.copy() for n, v in base.items()}
        for (name, idx), v in zip(where, x, strict=True):
            p[name][idx] = v
        f = model.evaluate(rec.times, start, end, p, preset.variant)
        r = np.where(ok, f + rest - y, 0.0) * w
        c = 0.5 * float(r @ r)
        if c < best["cost"]:
            best["cost"] = c
            if c <= target and best["t_target"] is None:
                best["t_target"] = time.perf_counter() - t0
        return r

    def callback(intermediate_result):
        return best["t_target"] is not None or time.perf_counter() - t0 > max_s

    sol = least_squares(fun, x0, bounds=(lo, hi), method="trf", jac="2-point",
                        callback=callback)
    t = time.perf_counter() - t0
    how = ("reached the target" if best["t_target"] is not None
           else "time cap" if sol.status == -2 else "converged")
    return t, count[0], float(sol.cost), sol.x, how, best["t_target"]


def demo_once(quiet: bool = False) -> dict:
    """Refine the whole demo session once with its own settings (no time cap); a summary."""
    from core.refine import RefineOptions, refine
    from core.session import Session

    demo = Session.load(ROOT / "sessions" / "demo.json")
    drecs, _ = demo.load_recordings()
    opts = RefineOptions.from_settings(demo.settings, demo.fit_channels)
    opts.max_time_s = None  # measure the whole fit, not the session's cap
    t0 = time.perf_counter()
    dres = refine(drecs, demo.preset, demo, opts)
    seconds = time.perf_counter() - t0
    per = {}
    for ch, pc in dres.per_channel.items():
        b = [chs[ch].mae_mm for chs in dres.before.values() if ch in chs]
        a = [chs[ch].mae_mm for chs in dres.after.values() if ch in chs]
        per[ch] = {"mae_before": statistics.mean(b), "mae_after": statistics.mean(a),
                   "cost": pc["cost"], "status": pc["status"]}
    maes = [e.mae_mm for chs in dres.after.values() for e in chs.values()
            if math.isfinite(e.mae_mm)]
    before = [e.mae_mm for chs in dres.before.values() for e in chs.values()
              if math.isfinite(e.mae_mm)]
    out = {"seconds": seconds, "recordings": len(dres.before), "channels": list(dres.per_channel),
           "n_free": len(dres.free), "n_iter": dres.n_iter, "n_evals": dres.n_evals,
           "status": dres.status.value, "max_iter": opts.max_iter, "per_channel": per,
           "mae_before": statistics.mean(before), "mae_after": statistics.mean(maes)}
    if not quiet:
        print(json.dumps(out))
    return out


def main() -> int:
    ap = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    ap.add_argument("--naive-max-s", type=float, default=1800.0,
                    help="wall-time cap of the naive peer (s)")
    ap.add_argument("--skip-naive", action="store_true")
    ap.add_argument("--skip-demo", action="store_true")
    ap.add_argument("--max-iter", type=int, default=200)
    ap.add_argument("--demo-repeats", type=int, default=2,
                    help="cold (fresh process) and warm runs of the whole demo session")
    ap.add_argument("--demo-once", action="store_true", help=argparse.SUPPRESS)
    args = ap.parse_args()
    if args.demo_once:
        import jax  # noqa: F401  (imported before timing: the import is not compilation)

        demo_once()
        return 0

    import jax  # noqa: F401  (imported before timing: the import is not compilation)

    from core.refine import RefineOptions, prepare_problem, refine
    from core.session import Session

    session = Session.load(ROOT / "sessions" / "hprc.json")
    recs, problems = session.load_recordings()
    if problems:
        print("\n".join(problems), file=sys.stderr)
        return 2
    rec = recs[0]
    seed = session.preset
    bounds = bench_bounds(session)
    name = Path(rec.path).name
    rows = []

    def run(backend, label):
        opts = RefineOptions(channels=["LO"], backend=backend, max_iter=args.max_iter,
                             max_time_s=None, noise_mm=NOISE_MM, min_tokens=1)
        t0 = time.perf_counter()
        r = refine([rec], seed, bounds, opts)
        cold = time.perf_counter() - t0
        warm = []
        for _ in range(3):
            t0 = time.perf_counter()
            r = refine([rec], seed, bounds, opts)
            warm.append(time.perf_counter() - t0)
        rows.append({"peer": label, "warm": statistics.median(warm), "cold": cold,
                     "evals": r.n_evals, "jac": r.n_jac, "cost": r.per_channel["LO"]["cost"],
                     "mae": r.after[name]["LO"].mae_mm, "status": r.status.value})
        return r

    res = run("jaxopt", "jaxopt (LM)")
    n_free = len(res.free)
    run("scipy", "scipy-jax (TRF)")

    if not args.skip_naive:
        problem = prepare_problem([rec], seed, bounds, RefineOptions(
            channels=["LO"], noise_mm=NOISE_MM, min_tokens=1))
        keys = problem.keys[0]
        lo = np.array([p.trust_lower for p in problem.params[0]])
        hi = np.array([p.trust_upper for p in problem.params[0]])
        x0 = np.array([seed.get(*k) for k in keys])
        target = rows[0]["cost"]
        t, n, cost, x, how, t_target = naive_fit(rec, seed, keys, lo, hi, x0, target,
                                                 args.naive_max_s)
        q = seed.copy()
        for k, v in zip(keys, x, strict=True):
            q.set(*k, float(v))
        from core.metrics import recording_errors

        mae = recording_errors(q, rec, ["LO"])["LO"].mae_mm
        rows.append({"peer": "naive (TRF, FD, numpy)", "warm": t, "cold": t, "evals": n,
                     "jac": 0, "cost": cost, "mae": mae, "status": how})

    naive = rows[-1] if not args.skip_naive else None
    print(f"HPRC {name}, LO, {n_free} free parameters "
          f"({', '.join(FREE)}), {rec.channels['LO'].size} frames, {len(rec.phones)} phones")
    print(f"{'peer':<24} {'warm s':>8} {'cold s':>8} {'evals':>7} {'jac':>5} "
          f"{'cost mm^2':>11} {'MAE mm':>7} {'x naive':>8}  status")
    for r in rows:
        ratio = "" if naive is None else f"{naive['warm'] / r['warm']:8.0f}"
        print(f"{r['peer']:<24} {r['warm']:8.3f} {r['cold']:8.3f} {r['evals']:7d} "
              f"{r['jac']:5d} {r['cost']:11.5f} {r['mae']:7.3f} {ratio:>8}  {r['status']}")

    if not args.skip_demo:
        demo_rows = []
        # cold: a fresh process (imports done before the clock starts; tracing and
        # compilation included), then warm in this process (after one untimed run)
        for _ in range(args.demo_repeats):
            out = subprocess.run([sys.executable, __file__, "--demo-once"], check=True,
                                 capture_output=True, text=True).stdout
            demo_rows.append(json.loads(out.strip().splitlines()[-1]))
        cold = [r["seconds"] for r in demo_rows]
        demo_once(quiet=True)
        warm = [demo_once(quiet=True)["seconds"] for _ in range(args.demo_repeats)]
        d = demo_rows[0]
        print(f"whole demo session: {d['recordings']} recordings with phones, channels "
              f"{' '.join(d['channels'])}, {d['n_free']} free parameters, max_iter "
              f"{d['max_iter']} (no time cap)")
        print(f"{'':<24} {'cold s':>8} {'warm s':>8} {'iter':>5} {'evals':>6}  status")
        print(f"{'jaxopt (LM)':<24} {min(cold):8.2f} {min(warm):8.2f} {d['n_iter']:5d} "
              f"{d['n_evals']:6d}  {d['status']}   (best of {args.demo_repeats}; all cold "
              f"{', '.join(f'{c:.2f}' for c in cold)}; warm {', '.join(f'{w:.2f}' for w in warm)})")
        print(f"{'channel':<8} {'MAE before':>11} {'MAE after':>10} {'cost':>9}  status "
              "(MAE: mean over the recordings, mm)")
        for ch, m in d["per_channel"].items():
            print(f"{ch:<8} {m['mae_before']:11.3f} {m['mae_after']:10.3f} {m['cost']:9.5f}  "
                  f"{m['status']}")
        print(f"mean MAE {d['mae_before']:.3f} -> {d['mae_after']:.3f} mm")
    print(f"load: {os.getloadavg()[0]:.2f} {os.getloadavg()[1]:.2f} {os.getloadavg()[2]:.2f} "
          f"on {os.cpu_count()} cores (1, 5, 15 min)")
    return 0


if __name__ == "__main__":
    sys.exit(main())
