"""Reading a long CSV recording: a 2-hour table at 500 Hz (3.6 million rows, the MOCHA
recording's lip and jaw coils tiled) through ``coartic inspect``.
Prints the wall time and the growth of the peak resident memory (the targets: well under
10 s and a few hundred MB).

    .venv/bin/python bench/long_csv.py [--hours H]
"""

from __future__ import annotations

import argparse
import resource
import sys
import tempfile
import time
from pathlib import Path

import numpy as np

ROOT = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(ROOT))


def peak_mb() -> float:
    return resource.getrusage(resource.RUSAGE_SELF).ru_maxrss / 1024.0


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--hours", type=float, default=2.0)
    args = ap.parse_args(argv)
    import contextlib
    import io

    from cli.main import main as coartic

    rows = np.loadtxt(ROOT / "data" / "mocha" / "fsew0_001.ema")[:, 2:8] / 100.0
    n = int(args.hours * 3600 * 500)
    with tempfile.TemporaryDirectory(prefix="coartic-long-") as tmp:
        path = Path(tmp) / "long.csv"
        with open(path, "w", encoding="ascii") as fh:
            fh.write("time,UL_x,UL_y,LL_x,LL_y,JW_x,JW_y\n")
            block = 100_000
            for a in range(0, n, block):
                k = np.arange(a, min(n, a + block))
                data = np.column_stack([k / 500.0, rows[k % len(rows)]])
                np.savetxt(fh, data, fmt="%.4f", delimiter=",")
        size_mb = path.stat().st_size / 1e6
        before = peak_mb()
        t0 = time.perf_counter()
        out = io.StringIO()
        with contextlib.redirect_stdout(out):
            status = coartic(["inspect", str(path)])
        elapsed = time.perf_counter() - t0
        growth = peak_mb() - before
    if status != 0:
        print(f"inspect failed (status {status})", file=sys.stderr)
        return 1
    first = out.getvalue().splitlines()[:3]
    print(f"coartic inspect: {n:,} rows ({size_mb:.0f} MB of CSV) in {elapsed:.1f} s, peak "
          f"memory +{growth:.0f} MB")
    print("\n".join("  " + ln for ln in first))
    return 0


if __name__ == "__main__":
    sys.exit(main())
