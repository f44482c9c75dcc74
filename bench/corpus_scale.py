"""A corpus at the size users have: time and peak memory of fitting, selecting and
evaluating, each cold in a fresh process, against the targets.

    .venv/bin/python bench/corpus_scale.py [--n 100] [--evaluate 1000] [--workers 2]
        [--big 500] [--long 3600] [--folder DIR] [--only plain select evaluate cluster]

The corpus is SYNTHETIC (:mod:`bench.synthetic_corpus`, every file named ``SYNTHETIC-...``):
English-like phone strings with a known truth on LO, LLP and JO. Each figure is a command a
user runs, ``coartic fit SESSION --json`` (plain), ``coartic fit SESSION --select --json``
and ``coartic evaluate --preset P ... --json``, started in a fresh process (its compiles
included) and timed from the outside; its peak resident memory is the child's own
``ru_maxrss`` (``os.wait4``). Printed against the targets:

* a plain fit of ``--n`` (100) utterances x 3 channels <= 30 s;
* the same with selection <= 120 s; ``--big N``: N (500) with selection <= 10 min;
* ``evaluate`` of ``--evaluate`` (1000) utterances <= 30 s;
* peak resident memory <= 1.5 GB for ``--big`` and for ``--long T`` (bench/long_fit.py's
  real sentence tiled T times: 3600 is about 2 hours and 100,000 phones).

``--workers N`` (with ``select`` in ``--only``) runs the selection again on a local Dask
cluster of N worker processes and prints both times and their ratio (the same grid).
"""

from __future__ import annotations

import argparse
import json
import math
import os
import subprocess
import sys
import tempfile
import time
from dataclasses import replace
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(ROOT))

from bench.learning_curve import CHANNELS, SEED, session_for  # noqa: E402
from bench.synthetic_corpus import CorpusSpec, make_corpus  # noqa: E402
from core.preset import Preset  # noqa: E402

GB = 1024.0


def child(argv: list[str]) -> tuple[float, float, str]:
    """Run ``argv`` in a fresh process; (seconds, its peak resident memory in MB, stdout)."""
    env = {**os.environ, "PYTHONPATH": str(ROOT)}
    t0 = time.perf_counter()
    with tempfile.TemporaryFile() as out:
        proc = subprocess.Popen(argv, stdout=out, stderr=subprocess.DEVNULL, env=env, cwd=ROOT)
        _, status, usage = os.wait4(proc.pid, 0)
        seconds = time.perf_counter() - t0
        proc.returncode = os.waitstatus_to_exitcode(status)
        out.seek(0)
        text = out.read().decode()
    if proc.returncode not in (0, 1):
        raise SystemExit(f"{' '.join(argv[:4])} ... failed ({proc.returncode})")
    return seconds, usage.ru_maxrss / 1024, text


def figures(out: str) -> dict:
    """A fit's JSON less its timings: what must be the same wherever it ran."""
    fit = json.loads(out)
    for row in (fit.get("selection") or {}).get("candidates", []):
        row.pop("elapsed_s", None)
    fit.pop("elapsed_s", None)
    return fit


def largest_difference(a: object, b: object) -> float:
    """The largest relative difference between the numbers of two JSON values of one
    structure (inf where the structure or a non-number differs)."""
    if isinstance(a, dict) and isinstance(b, dict):
        if a.keys() != b.keys():
            return math.inf
        return max((largest_difference(a[k], b[k]) for k in a), default=0.0)
    if isinstance(a, list) and isinstance(b, list):
        if len(a) != len(b):
            return math.inf
        return max((largest_difference(x, y) for x, y in zip(a, b, strict=True)), default=0.0)
    if isinstance(a, (int, float)) and isinstance(b, (int, float)) \
            and not isinstance(a, bool) and not isinstance(b, bool):
        if a == b:
            return 0.0
        return abs(a - b) / max(abs(a), abs(b))
    return 0.0 if a == b else math.inf


def coartic(*args: str) -> list[str]:
    return [sys.executable, "-m", "cli.main", *args]


def line(what: str, seconds: float, peak_mb: float, limit_s: float | None,
         limit_mb: float | None = None, out: str = "") -> None:
    verdict = []
    if out.startswith("{"):  # a fit's JSON: how it ended
        fit = json.loads(out)
        verdict.append(f"{fit['status']}, {fit['n_evals']} evaluations")
    if limit_s is not None:
        verdict.append(f"{'ok' if seconds <= limit_s else 'OVER'} (target <= {limit_s:g} s)")
    if limit_mb is not None:
        verdict.append(f"peak {'ok' if peak_mb <= limit_mb else 'OVER'} "
                       f"(target <= {limit_mb / GB:g} GB)")
    print(f"{what:<44} {seconds:7.1f} s  peak {peak_mb:6.0f} MB  {'; '.join(verdict)}",
          flush=True)


def main() -> int:
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("--n", type=int, default=100, help="utterances fitted")
    ap.add_argument("--evaluate", type=int, default=1000, help="utterances evaluated")
    ap.add_argument("--workers", type=int, default=2,
                    help="worker processes of the local cluster the selection runs on again "
                         "(0: not)")
    ap.add_argument("--big", type=int, default=0,
                    help="also fit this many utterances with selection (500: <= 10 min)")
    ap.add_argument("--long", type=int, default=0,
                    help="also refine bench/long_fit.py's sentence tiled this many times "
                         "(3600: 2 hours, 100k phones)")
    ap.add_argument("--only", nargs="+", default=["plain", "select", "evaluate", "cluster"],
                    choices=("plain", "select", "evaluate", "cluster"))
    ap.add_argument("--folder", help="where to write the corpus (default: a temporary one)")
    args = ap.parse_args()
    seed = Preset.load(SEED)
    n_corpus = max(args.n, args.big, args.evaluate if "evaluate" in args.only else 0)
    spec = replace(CorpusSpec(), channels=CHANNELS, n_utterances=n_corpus)
    with tempfile.TemporaryDirectory() as tmp:
        folder = Path(args.folder or tmp) / "SYNTHETIC-corpus"
        t0 = time.perf_counter()
        corpus = make_corpus(folder, seed, spec)
        minutes = sum(float(p.with_suffix(".lab").read_text().split()[-2])
                      for p in corpus.paths[: args.n]) / 60
        print(f"SYNTHETIC corpus: {n_corpus} utterances in {folder} "
              f"({time.perf_counter() - t0:.0f} s to write); the first {args.n}: "
              f"{minutes:.1f} min of speech", flush=True)
        session = session_for(folder, args.n, corpus.paths, seed)
        if "plain" in args.only:
            s, mb, out = child(coartic("fit", str(session), "--json"))
            line(f"fit, {args.n} utterances x {len(CHANNELS)} channels", s, mb, 30, out=out)
        if "select" in args.only:
            s, mb, out = child(coartic("fit", str(session), "--select", "--json"))
            line(f"fit --select, {args.n} utterances", s, mb, 120, out=out)
            if "cluster" in args.only and args.workers:
                s2, mb2, out2 = child(coartic("fit", str(session), "--select", "--json",
                                              "--workers", str(args.workers)))
                line(f"fit --select --workers {args.workers} (local cluster)", s2, mb2, 120,
                     out=out2)
                one, two = figures(out), figures(out2)
                same = one["selection"] == two["selection"]
                print(f"{'':<44} the same selection (every fold's figures, the choice): "
                      f"{same}", flush=True)
                print(f"{'':<44} the refit, the same to a relative "
                      f"{largest_difference(one, two):.1e}", flush=True)
                print(f"{'':<44} in-process / cluster: {s / s2:.2f}x", flush=True)
        if "evaluate" in args.only:
            paths = [str(p) for p in corpus.paths[: args.evaluate]]
            s, mb, _ = child(coartic("evaluate", "--preset", str(SEED), *paths, "--json"))
            line(f"evaluate, {len(paths)} utterances", s, mb, 30)
        if args.big:
            big = session_for(folder, args.big, corpus.paths, seed)
            s, mb, out = child(coartic("fit", str(big), "--select", "--json"))
            line(f"fit --select, {args.big} utterances", s, mb, 600, 1.5 * GB, out)
    if args.long:
        s, mb, _ = child([sys.executable, str(ROOT / "bench" / "long_fit.py"),
                          "--one", str(args.long)])
        line(f"long_fit.py, {args.long} tiles", s, mb, None, 1.5 * GB)
    return 0


if __name__ == "__main__":
    sys.exit(main())
