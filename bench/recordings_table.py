"""The Recordings panel at 500 rows: how long its refresh takes, and its RMSE column.

Builds a document of ROWS recordings (the bundled HPRC and MOCHA sentences, each referenced
ROWS/2 times, the loaded recordings shared), shows the Recordings panel alone offscreen at
the width of its side panel, and times (median of REPEATS, ms, with the repaint):

* **refresh, other rows**: one recording more (the table resets) — against its peer, a
  plain ``QTableWidget`` filled with the same texts and tooltips (what a widget-based list
  does on every change);
* **refresh, same rows**: another recording selected (the rows repaint);
* **RMSE after an edit**: the values have rested, the rows shown are computed again —
  against its peer, the RMSE of every row computed at once.

    QT_QPA_PLATFORM=offscreen .venv/bin/python bench/recordings_table.py [--rows N]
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


def _document(rows: int, own: bool = False):  # noqa: ANN202 - a gui.document.Document
    """A document of ``rows`` recordings: the HPRC and MOCHA sentences in turn, the loaded
    recordings shared (``own``: each row a recording of its own, its samples its own)."""
    import dataclasses

    from core.loaders import load_recording
    from core.preset import Preset
    from core.session import RecordingRef, Session
    from gui.document import Document
    from tests.paths import DEMO_PRESET, HPRC, MOCHA

    recs = [load_recording(HPRC), load_recording(MOCHA)]
    session = Session.new(Preset.load(DEMO_PRESET))
    pairs = []
    for k in range(rows):
        rec = dataclasses.replace(recs[k % 2]) if own else recs[k % 2]
        ref = session.add(RecordingRef(rec.path.as_posix(), id=f"{k:03d}_{rec.path.name}",
                                       speaker=f"S{k % 8}" if k % 2 == 0 else None))
        pairs.append((ref, rec))
    return Document(session, pairs)


def _ms(fn, repeats: int, app) -> float:  # noqa: ANN001
    """The median wall time (ms) of ``fn()`` and the events it posts (the repaint)."""
    times = []
    for _ in range(repeats):
        t = time.perf_counter()
        fn()
        app.processEvents()
        times.append((time.perf_counter() - t) * 1000)
    return statistics.median(times)


def _widget_fill(table, model) -> None:  # noqa: ANN001
    """The peer: every cell of a QTableWidget set anew, with the rows' tooltips."""
    from PySide6 import QtWidgets

    from gui.recordings_model import COLUMNS, RMSE, tooltip

    table.setRowCount(0)
    table.setRowCount(model.rowCount())
    for r, (ref, rec) in enumerate(model.pairs):
        tip = tooltip(ref, rec)
        for c in range(len(COLUMNS)):
            item = QtWidgets.QTableWidgetItem("" if c == RMSE else model.text(r, c))
            item.setToolTip(tip)
            table.setItem(r, c, item)


def main() -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--rows", type=int, default=500)
    ap.add_argument("--repeats", type=int, default=7)
    args = ap.parse_args()

    from PySide6 import QtWidgets

    from gui.app import application
    from gui.recordings_model import COLUMNS, fit_rmse
    from gui.recordings_panel import RecordingsPanel

    app = application()
    doc = _document(args.rows)
    panel = RecordingsPanel(doc)
    panel.resize(340, 700)
    panel.show()
    app.processEvents()
    model = panel.model
    extra = doc.pairs[0]

    def other_rows() -> None:  # one recording more, then one fewer: two resets
        doc.insert_recordings(len(doc.pairs), [extra])
        doc.remove_recordings(len(doc.pairs) - 1, 1)

    reset_ms = _ms(other_rows, args.repeats, app) / 2
    peer = QtWidgets.QTableWidget(0, len(COLUMNS))
    peer.resize(340, 700)
    peer.show()
    fill_ms = _ms(lambda: _widget_fill(peer, model), args.repeats, app)
    k = [0]

    def select() -> None:
        k[0] = (k[0] + 1) % args.rows
        doc.set_current(k[0])

    select_ms = _ms(select, args.repeats, app)

    shown = {"rows": 0}

    def rested() -> None:
        before = model.computed
        model.recompute()  # what the timer calls once the values rest
        app.processEvents()
        shown["rows"] = model.computed - before

    rmse_ms = _ms(rested, args.repeats, app)
    channels = doc.fit_channels()
    all_ms = _ms(lambda: [fit_rmse(doc.preset, rec, channels) for _, rec in doc.pairs],
                 max(1, args.repeats // 3), app)

    print(f"Recordings panel, {args.rows} rows, median of {args.repeats} (ms):")
    print(f"  refresh, other rows (table reset)   {reset_ms:8.1f}   peer QTableWidget fill "
          f"{fill_ms:8.1f}   ratio {reset_ms / fill_ms:.3f}")
    print(f"  refresh, same rows (selection)      {select_ms:8.1f}")
    print(f"  RMSE after an edit ({shown['rows']} rows shown)     "
          f"{rmse_ms:8.1f}   peer every row {all_ms:8.1f}   ratio {rmse_ms / all_ms:.3f}")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
