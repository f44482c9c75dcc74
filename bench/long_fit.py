"""Refining a long recording: memory bounded by the fit's windows, not by the recording.

    .venv/bin/python bench/long_fit.py [--tiles N]

The real HPRC sentence repeated N times end to end (default 600: 26 minutes, 16,800 phones)
is refined on LO for two iterations; prints the time and the peak resident memory, and the
same for a tenth of the length, so that the growth per minute of speech shows.
"""

from __future__ import annotations

import argparse
import resource
import subprocess
import sys
import time
from dataclasses import replace
from pathlib import Path

import numpy as np

ROOT = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(ROOT))


def run(tiles: int) -> None:
    from core.options import RefineOptions
    from core.recording import Segment
    from core.refine import refine
    from core.session import Session

    session = Session.load(ROOT / "sessions" / "hprc.json")
    rec = session.load_recordings()[0][0]
    dur = rec.n_frames / rec.rate
    phones = [Segment(s.label, s.start + k * dur, s.end + k * dur)
              for k in range(tiles) for s in rec.phones]
    long = replace(rec, channels={c: np.tile(v, tiles) for c, v in rec.channels.items()},
                   phones=phones, words=[], sensors={}, audio=None,
                   rest_override=dict(rec.rest))
    options = replace(RefineOptions.from_settings(session.settings, ["LO"]), max_iter=2,
                      max_time_s=None, adapt_offset=False)
    t0 = time.perf_counter()
    result = refine([long], session.preset, session, options)
    el = time.perf_counter() - t0
    peak = resource.getrusage(resource.RUSAGE_SELF).ru_maxrss / 1024
    print(f"{tiles} tiles: {long.duration / 60:.1f} min, {len(phones)} phones, "
          f"{long.n_frames} frames: {el:.1f} s, peak {peak:.0f} MB, {result.status.value}",
          flush=True)


def main() -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--tiles", type=int, default=600)
    ap.add_argument("--one", type=int, help=argparse.SUPPRESS)
    args = ap.parse_args()
    if args.one:
        run(args.one)
        return 0
    for tiles in (max(1, args.tiles // 10), args.tiles):  # each in a fresh process
        subprocess.run([sys.executable, __file__, "--one", str(tiles)], check=True)
    return 0


if __name__ == "__main__":
    sys.exit(main())
