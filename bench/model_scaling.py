"""Model evaluation cost: the dense formula (eq. 6) against the fast path (section 5).

Synthetic utterances of 100 to 100,000 phones (see bench/_utterances.py), 6 channels, at
100 Hz and 500 Hz. Prints seconds per evaluation of all 6 channels for each path, their
ratio, the largest difference between them (mm), and the fast path's cost per frame and
channel (flat when the cost grows linearly). Where the dense formula would take more than
a few seconds it is run on an evenly spaced sample of the frames (its cost per frame does
not depend on which frames) and its time scaled to all frames (marked ~); the difference
is then taken on that sample.

End to end: ``coartic synth`` run as a command (interpreter start, imports, reading a .pho
file of 45,000 phones, the model, writing the file) for each output format at 100 fps, 6
channels, from a preset made of the same synthetic inventory, and as a CSV from the demo
preset on 45,000 of its own phones (7 channels), each beside the model alone on the same
phones (the ratio says what the command adds to it) and the CSV text beside
``numpy.savetxt`` of the same trajectories; with each run's CPU time (all its threads) and
the load average, since on a shared machine the wall time says as much about the others'
work as about this one. The project's modules are byte-compiled first, as Python does on
its own after a program's first run wherever ``PYTHONDONTWRITEBYTECODE`` is not set (it is
on some build machines).

    .venv/bin/python bench/model_scaling.py [--quick | --end-to-end]
"""

from __future__ import annotations

import argparse
import io
import json
import os
import resource
import subprocess
import sys
import tempfile
import time
from pathlib import Path

import numpy as np

sys.path.insert(0, str(Path(__file__).resolve().parents[1]))

from bench._utterances import (  # noqa: E402
    CHANNELS6,
    inventory,
    pho_of,
    pho_text,
    preset_json,
    utterance,
)
from core import animation, model  # noqa: E402
from core.preset import Preset  # noqa: E402
from core.synthesis import trajectories  # noqa: E402
from core.timings import read_timings  # noqa: E402

ROOT = Path(__file__).resolve().parents[1]
DEMO_PRESET = ROOT / "sessions" / "demo_preset.json"

DENSE_PAIRS_MAX = 6e7  # frames x phones x channels evaluated densely at most


def best_of(repeat: int, fn, *args) -> tuple[float, np.ndarray]:
    best, out = np.inf, None
    for _ in range(repeat):
        t0 = time.perf_counter()
        out = fn(*args)
        best = min(best, time.perf_counter() - t0)
    return best, out


def dense(times, start, end, p):
    # one channel at a time, in frame chunks: the plain formula, without running out of memory
    out = np.empty((len(CHANNELS6), times.size))
    step = max(1, int(2e7 // start.size))
    for c in range(len(CHANNELS6)):
        pc = {k: v[c] for k, v in p.items()}
        for a in range(0, times.size, step):
            out[c, a:a + step] = model.evaluate(times[a:a + step], start, end, pc)
    return out


def _cpu_best(repeat: int, fn, *args) -> tuple[float, float, object]:
    """(best wall s, best CPU s of this process over its threads, the result)."""
    wall, cpu, out = np.inf, np.inf, None
    for _ in range(repeat):
        c0, t0 = time.process_time(), time.perf_counter()
        out = fn(*args)
        wall, cpu = min(wall, time.perf_counter() - t0), min(cpu, time.process_time() - c0)
    return wall, cpu, out


def _savetxt(anim: animation.Animation) -> str:
    buf = io.StringIO()
    np.savetxt(buf, np.column_stack([anim.times, *anim.channels.values()]), fmt="%.6f",
               delimiter=",", header="", comments="")
    return buf.getvalue()


def end_to_end(n: int = 45_000, fps: float = 100.0) -> None:
    rng = np.random.default_rng(2026)
    inv = inventory(rng)
    demo = Preset.load(DEMO_PRESET)
    with tempfile.TemporaryDirectory() as tmp:
        folder = Path(tmp)
        (folder / "synthetic.json").write_text(json.dumps(preset_json(inv)))
        (folder / "synthetic.pho").write_text(pho_text(rng, n, inv))
        (folder / "demo.pho").write_text(
            pho_of(rng, n, ["_"] + [ph for ph in demo.phoneme_names() if ph != "#"]))
        subprocess.run([sys.executable, "-m", "compileall", "-q", "core", "cli"], cwd=ROOT,
                       check=True, capture_output=True)
        cases = (("the synthetic inventory", folder / "synthetic.json", folder / "synthetic.pho",
                  ("csv", "fap", "livelink")),
                 ("the demo preset", DEMO_PRESET, folder / "demo.pho", ("csv",)))
        for what, preset_path, pho, formats in cases:
            preset = Preset.load(preset_path)
            phones = read_timings(pho)
            times = np.arange(0.0, phones[-1].end, 1.0 / fps)
            chans = preset.channel_names()
            t_model, c_model, _ = _cpu_best(2, trajectories, preset, phones, times, chans)
            print(f"end to end, {what}: {n} phones ({phones[-1].end / 3600:.2f} h), "
                  f"{len(chans)} channels, {fps:g} fps, {times.size} frames; model alone "
                  f"{t_model:.2f} s (CPU {c_model:.2f} s)")
            anim = animation.animate(preset, phones, fps)
            t_csv, _, _ = _cpu_best(2, animation.csv_text, anim)
            t_peer, _, _ = _cpu_best(1, _savetxt, anim)
            print(f"  CSV text {t_csv:.2f} s; numpy.savetxt of the same {t_peer:.2f} s "
                  f"({t_peer / t_csv:.1f}x)")
            for fmt in formats:
                out = folder / f"out.{fmt}"
                cmd = [sys.executable, "-m", "cli.main", "synth", "--preset", str(preset_path),
                       "--labels", str(pho), "--out", str(out), "--format", fmt, "--fps",
                       f"{fps:g}"]
                r0 = resource.getrusage(resource.RUSAGE_CHILDREN)
                t0 = time.perf_counter()
                subprocess.run(cmd, cwd=ROOT, check=True, capture_output=True)
                t = time.perf_counter() - t0
                r1 = resource.getrusage(resource.RUSAGE_CHILDREN)
                cpu = r1.ru_utime - r0.ru_utime + r1.ru_stime - r0.ru_stime
                print(f"  coartic synth --format {fmt:<8} {t:6.2f} s  (CPU {cpu:5.2f} s over "
                      f"its threads; {t / t_model:.2f}x the model alone; "
                      f"{out.stat().st_size / 1e6:.0f} MB)", flush=True)
        print(f"  load average {os.getloadavg()[0]:.1f} on {os.cpu_count()} cores")


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--quick", action="store_true", help="only up to 10,000 phones")
    ap.add_argument("--end-to-end", action="store_true",
                    help="only the end-to-end figures of coartic synth")
    args = ap.parse_args()
    if args.end_to_end:
        end_to_end()
        return
    sizes = [100, 1_000, 10_000] + ([] if args.quick else [45_000, 100_000])
    rng = np.random.default_rng(2026)
    inv = inventory(rng)
    print(f"{'phones':>8} {'rate':>5} {'frames':>9} {'speech':>8} {'dense s':>10} "
          f"{'fast s':>9} {'ratio':>8} {'max |diff| mm':>14} {'fast us/frame/ch':>17}")
    for rate in (100, 500):
        for n in sizes:
            start, end, p = utterance(rng, n, inv)
            times = np.arange(0.0, end[-1], 1.0 / rate)
            repeat = 3 if n <= 10_000 else 1
            t_fast, f_fast = best_of(repeat, model.evaluate_fast, times, start, end, p)
            pairs = times.size * n * len(CHANNELS6)
            if pairs <= DENSE_PAIRS_MAX:
                t_dense, f_dense = best_of(1 if pairs > 1e7 else 3, dense, times, start, end, p)
                diff = np.abs(f_dense - f_fast).max()
                dense_s = f"{t_dense:.4f}"
            else:
                step = int(np.ceil(pairs / DENSE_PAIRS_MAX))
                sample = np.arange(0, times.size, step)
                t_part, f_dense = best_of(1, dense, times[sample], start, end, p)
                t_dense = t_part * times.size / sample.size
                diff = np.abs(f_dense - f_fast[:, sample]).max()
                dense_s = f"~{t_dense:.0f}"
            per = t_fast / (times.size * len(CHANNELS6)) * 1e6
            print(f"{n:>8} {rate:>5} {times.size:>9} {end[-1] / 60:>6.1f}mn {dense_s:>10} "
                  f"{t_fast:>9.4f} {t_dense / t_fast:>7.0f}x {diff:>14.1e} {per:>17.2f}",
                  flush=True)
    print()
    end_to_end()


if __name__ == "__main__":
    main()
