"""The window's fit/validation table at 500 recordings: one value edited, the figures again.

Builds a document of ROWS recordings, each its own loaded recording (copies of the bundled
HPRC and MOCHA sentences, so that no two share their samples), and times (median of
REPEATS, ms) the fit/validation table (``gui.error_panel.PartsTable``) computing its
figures on LO again after one value was edited:

* **a phoneme half the recordings have** (one of the HPRC sentence's that MOCHA's has not):
  the table asks the document's :class:`core.samples_cache.SamplesCache`, which computes
  again only the recordings whose model inputs changed — against its peer, every
  recording's samples computed (what the table did before, on every pause of a drag);
* **a phoneme every recording has**: the cache's cost when everything changed, against the
  same peer.

    QT_QPA_PLATFORM=offscreen .venv/bin/python bench/error_tables.py [--rows N]
        [--repeats N]
"""

from __future__ import annotations

import argparse
import os
import statistics
import sys
import time
from pathlib import Path

os.environ.setdefault("QT_QPA_PLATFORM", "offscreen")
sys.path.insert(0, str(Path(__file__).resolve().parents[1]))


def main() -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--rows", type=int, default=500)
    parser.add_argument("--repeats", type=int, default=5)
    args = parser.parse_args()

    from bench.recordings_table import _document
    from gui.app import application
    from gui.error_panel import PartsTable, part_figures

    application()
    doc = _document(args.rows, own=True)
    table = PartsTable(doc)
    preset = doc.preset
    hprc, mocha = doc.recordings[0], doc.recordings[1]
    names = {r: {preset.name_of(s.label) for s in r.phones} for r in (hprc, mocha)}
    half = sorted(names[hprc] - names[mocha])[0]
    every = sorted(names[hprc] & names[mocha] - {preset.name_of("sil")})[0]

    def timed(phoneme: str, cached: bool) -> float:
        times = []
        for k in range(args.repeats):
            value = preset.params(phoneme, "LO")["T"] + (0.5 if k % 2 else -0.5)
            preset.set(phoneme, "LO", "T", value)
            fit, val = table._parts()
            t = time.perf_counter()
            part_figures(preset, fit, "LO", doc.samples if cached else None)
            part_figures(preset, val, "LO", doc.samples if cached else None)
            times.append((time.perf_counter() - t) * 1000)
        return statistics.median(times)

    table.figures("LO")  # every recording's samples kept once
    print(f"fit/validation table, {args.rows} recordings, LO, median of {args.repeats} (ms):")
    for what, phoneme in ((f"{half!r}, in half of them", half), (f"{every!r}, in all", every)):
        mine, peer = timed(phoneme, True), timed(phoneme, False)
        print(f"  edit of {what:24s} {mine:9.1f}   every recording computed {peer:9.1f}"
              f"   ratio {mine / peer:.2f}")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
