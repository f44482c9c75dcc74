"""Cost of the model's exact velocity and acceleration (``core.kinematics.model_kinematics``)
against drawing the model's trajectory alone (``core.metrics.predicted_channel``, the path
every plot and figure takes), on the demo sentence and on it tiled end to end.

Each is timed after a first call (which compiles the derivatives for the array shapes: its
time is printed apart), as the fastest of ``--repeats`` calls; the ratio says what the exact
derivatives cost beside the trajectory. Also the largest difference between their
trajectories (they must agree: one set of equations) and the error of a central difference
of the drawn curve at the recording's own rate against the exact velocity, in mm/s.

    .venv/bin/python bench/kinematics.py [--tiles N ...] [--repeats N]
"""

from __future__ import annotations

import argparse
import sys
import time
from pathlib import Path

import numpy as np

sys.path.insert(0, str(Path(__file__).resolve().parents[1]))


def fastest(fn, repeats: int) -> float:
    best = np.inf
    for _ in range(repeats):
        t = time.perf_counter()
        fn()
        best = min(best, time.perf_counter() - t)
    return best


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--tiles", type=int, nargs="+", default=[1, 10, 100],
                    help="the demo sentence repeated this many times")
    ap.add_argument("--repeats", type=int, default=3)
    args = ap.parse_args(argv)

    from core import kinematics, metrics
    from core.loaders import load_recording
    from core.preset import Preset
    from tests.paths import DEMO_PRESET, HPRC
    from tests.recordings import tiled_recording

    preset = Preset.load(DEMO_PRESET)
    base = load_recording(HPRC, label_map=preset.label_map)
    print(f"model_kinematics vs predicted_channel, LO, demo preset, {HPRC.name} tiled:")
    for tiles in args.tiles:
        rec = tiled_recording(base, tiles)
        t = time.perf_counter()
        f, v, _ = kinematics.model_kinematics(preset, rec, "LO")
        first = time.perf_counter() - t
        kin = fastest(lambda rec=rec: kinematics.model_kinematics(preset, rec, "LO"),
                      args.repeats)
        traj = fastest(lambda rec=rec: metrics.predicted_channel(preset, rec, "LO"),
                       args.repeats)
        same = float(np.max(np.abs(f - metrics.predicted_channel(preset, rec, "LO"))))
        drawn = float(np.max(np.abs(np.gradient(f, rec.times) - v)))
        print(f"  {rec.duration:7.1f} s, {rec.n_frames:6d} frames, {len(rec.phones):5d} phones: "
              f"derivatives {kin * 1000:8.2f} ms (first call {first:.2f} s), trajectory "
              f"{traj * 1000:8.2f} ms, ratio {kin / traj:5.2f}; trajectories differ by "
              f"{same:.1e} mm; differences of the drawn curve off by up to {drawn:.0f} mm/s "
              f"(peak {np.max(np.abs(v)):.0f} mm/s)")
    return 0


if __name__ == "__main__":
    sys.exit(main())
