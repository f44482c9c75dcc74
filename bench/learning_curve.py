"""Learning curves: does a fit learn from data? Held-out error against the number of fitted
utterances, on a SYNTHETIC one-speaker corpus with a known truth.

    .venv/bin/python bench/learning_curve.py [--sizes 1 3 10 30 100] [--test 40]
        [--spec '{"rate_factor": 0.6}'] [--seed N] [--plot docs/figures/learning_curve.png]

The corpus (:mod:`bench.synthetic_corpus`, every file named ``SYNTHETIC-...``): the demo's
seed preset moved to a truth (targets by a few mm, dominance rates by a factor), utterances of
English-like phone strings, every token's target jittered, sensor noise added. The last
``--test`` utterances are held out; for each size n, a session fits the first n (channels LO,
LLP, JO, every other setting the session's default) exactly as a user would:

    coartic fit SESSION --select --out FITTED --json
    coartic export FITTED --out PRESET
    coartic evaluate --preset PRESET TEST ... --json

and the held-out RMSE (mm, pooled over the test utterances) is printed per channel beside the
seed's and the truth's (the floor: what token jitter and noise leave). Then the issue's
targets are checked: more data never worse beyond noise, at 20 utterances within 1.5 x the
truth's error on every channel, at 100 within 1.15 x the truth's and 0.6 x the seed's.
"""

from __future__ import annotations

import argparse
import contextlib
import io
import json
import sys
import tempfile
import time
from dataclasses import replace
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(ROOT))

from bench.synthetic_corpus import CorpusSpec, make_corpus  # noqa: E402
from cli.main import main as coartic  # noqa: E402
from core.preset import Preset  # noqa: E402
from core.session import Session  # noqa: E402

SEED = ROOT / "sessions" / "demo_preset.json"
CHANNELS = ("LO", "LLP", "JO")
#: "more data is never worse beyond noise": a larger corpus may be this much worse (relative)
NOISE = 0.03


def run(argv: list[str]) -> tuple[int, str]:
    """``coartic argv`` in this process (its compiled functions stay for the next); returns
    the exit status and what it printed."""
    out = io.StringIO()
    with contextlib.redirect_stdout(out):
        code = coartic(argv)
    return code, out.getvalue()


def held_out(preset: Path, test: list[Path]) -> dict[str, float]:
    code, text = run(["evaluate", "--preset", str(preset), *map(str, test), "--channels",
                      *CHANNELS, "--json"])
    if code:
        raise SystemExit(f"evaluate failed ({code})")
    pooled = json.loads(text)["pooled"]
    return {c: pooled[c]["rmse_mm"] for c in CHANNELS}


def session_for(folder: Path, n: int, paths: list[Path], seed: Preset,
                settings: dict | None = None) -> Path:
    s = Session.new(seed.copy())
    for k, v in (settings or {}).items():
        setattr(s.settings, k, v)
    s.path = folder / f"SYNTHETIC-session-{n:03d}.json"
    for p in paths[:n]:
        s.add_recording(p)
    s.fit_channels = list(CHANNELS)
    return s.save(s.path)


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("--sizes", type=int, nargs="+", default=[1, 3, 10, 20, 30, 100])
    ap.add_argument("--test", type=int, default=40, help="held-out utterances")
    ap.add_argument("--spec", default="{}", help="JSON of CorpusSpec fields to change")
    ap.add_argument("--seed", type=int, default=0, help="the corpus's random seed")
    ap.add_argument("--folder", help="where to write the corpus (default: a temporary one)")
    ap.add_argument("--plot", help="write the learning curves as a PNG here")
    ap.add_argument("--settings", default="{}",
                    help="JSON of session settings to change from the defaults (to compare)")
    args = ap.parse_args()
    seed = Preset.load(SEED)
    spec = replace(CorpusSpec(), **json.loads(args.spec), channels=CHANNELS, seed=args.seed,
                   n_utterances=max(args.sizes) + args.test)
    with tempfile.TemporaryDirectory() as tmp:
        folder = Path(args.folder or tmp) / "SYNTHETIC-corpus"
        corpus = make_corpus(folder, seed, spec)
        fit_paths, test = corpus.paths[: -args.test], corpus.paths[-args.test:]
        print(f"SYNTHETIC corpus: {spec.n_utterances} utterances in {folder} "
              f"(seed {spec.seed}; {args.test} held out); spec {json.dumps(spec.__dict__)}")
        (folder / "seed.json").write_text(SEED.read_text())
        floor = held_out(folder / "SYNTHETIC-truth.json", test)
        start = held_out(folder / "seed.json", test)
        rows: dict[int, tuple[dict[str, float], float, dict]] = {}
        for n in args.sizes:
            session = session_for(folder, n, fit_paths, seed, json.loads(args.settings))
            fitted = folder / f"SYNTHETIC-fitted-{n:03d}.json"
            preset = folder / f"SYNTHETIC-preset-{n:03d}.json"
            t0 = time.perf_counter()
            code, text = run(["fit", str(session), "--select", "--out", str(fitted), "--json"])
            seconds = time.perf_counter() - t0
            if code:
                raise SystemExit(f"fit --select failed on {n} utterances ({code})")
            report = json.loads(text)
            run(["export", str(fitted), "--out", str(preset)])
            rows[n] = (held_out(preset, test), seconds, report.get("selection") or {})
            print(f"  fitted {n} utterance(s) in {seconds:.0f} s: "
                  + ", ".join(f"{c} {rows[n][0][c]:.3f}" for c in CHANNELS), flush=True)
    print()
    print(f"held-out RMSE (mm) on {args.test} SYNTHETIC utterances; in brackets x the truth's")
    print(f"{'fitted':>10}  " + "  ".join(f"{c:>14}" for c in CHANNELS) + "    time  chosen")
    print(f"{'seed':>10}  " + "  ".join(f"{start[c]:6.3f} ({start[c] / floor[c]:4.2f}x)"
                                        for c in CHANNELS))
    for n, (err, seconds, sel) in rows.items():
        chosen = sel.get("chosen", {})
        print(f"{n:>10}  " + "  ".join(f"{err[c]:6.3f} ({err[c] / floor[c]:4.2f}x)"
                                       for c in CHANNELS)
              + f"  {seconds:5.0f} s  " + "; ".join(f"{c} {chosen.get(c, '?')}" for c in CHANNELS))
    print(f"{'truth':>10}  " + "  ".join(f"{floor[c]:6.3f}        " for c in CHANNELS))
    print()
    checks = []
    sizes = sorted(rows)
    for a, b in zip(sizes, sizes[1:], strict=False):
        worse = [c for c in CHANNELS if rows[b][0][c] > rows[a][0][c] * (1 + NOISE)]
        checks.append((f"{a} -> {b} utterances never worse (beyond {NOISE:.0%})", not worse,
                       ", ".join(worse)))
    for n, limit in ((20, 1.5), (100, 1.15)):
        if n in rows:
            bad = [c for c in CHANNELS if rows[n][0][c] > limit * floor[c]]
            checks.append((f"at {n}: <= {limit} x the truth's error", not bad, ", ".join(bad)))
    if 100 in rows:
        bad = [c for c in CHANNELS if rows[100][0][c] > 0.6 * start[c]]
        checks.append(("at 100: <= 0.6 x the seed's error", not bad, ", ".join(bad)))
    for what, ok, which in checks:
        print(f"{'PASS' if ok else 'FAIL'}  {what}" + ("" if ok else f" ({which})"))
    if args.plot:
        plot(Path(args.plot), rows, start, floor, args.test)
        print(f"wrote {args.plot}")


def plot(path: Path, rows: dict, start: dict[str, float], floor: dict[str, float],
         n_test: int) -> None:
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    sizes = sorted(rows)
    fig, axes = plt.subplots(1, len(CHANNELS), figsize=(10, 3.4), sharey=True)
    for ax, c in zip(axes, CHANNELS, strict=True):
        ax.plot(sizes, [rows[n][0][c] for n in sizes], "o-", color="C0",
                label="fitted (fit --select)")
        ax.axhline(start[c], color="C3", ls="--", label="seed (unrefined)")
        ax.axhline(floor[c], color="C2", ls=":", label="truth (the floor)")
        ax.set_xscale("log")
        ax.set_title(c)
        ax.set_xlabel("fitted utterances")
        ax.grid(alpha=0.3)
    axes[0].set_ylabel(f"held-out RMSE (mm), {n_test} utterances")
    axes[0].set_ylim(bottom=0)
    axes[-1].legend(loc="upper right", fontsize=8)
    fig.suptitle("Learning curves on a SYNTHETIC one-speaker corpus", fontsize=10)
    fig.tight_layout()
    path.parent.mkdir(parents=True, exist_ok=True)
    fig.savefig(path, dpi=110)


if __name__ == "__main__":
    main()
