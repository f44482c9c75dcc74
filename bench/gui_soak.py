"""Soak of the GUI: 10,000 slider events and 1,000 target drags on the demo session.

Opens the demo session offscreen (without autosave or recovery questions), then moves the
parameter sliders (press, moves, release: the strokes of a user) and drags targets of the
LO plot with real mouse events, through the window's public widgets (``win.panel.rows``,
``win.plots.plots``). Reports the resident memory (RSS) after a warm-up and at the end, its
growth (the target is <= 10 MB) and every Qt warning printed meanwhile (the target is none).

    QT_QPA_PLATFORM=offscreen .venv/bin/python bench/gui_soak.py [--slider-events N]
        [--drags N] [--json]
"""

from __future__ import annotations

import argparse
import gc
import json
import os
import sys
import time
from pathlib import Path

os.environ.setdefault("QT_QPA_PLATFORM", "offscreen")
sys.path.insert(0, str(Path(__file__).resolve().parents[1]))

PARAMS = ("q_bw", "q_fw", "c_bw", "c_fw", "k_R", "T", "dt")
GROWTH_MB = 10.0


def rss_mb() -> float:
    """The process's resident memory (MB), from /proc (Linux) or getrusage's peak."""
    try:
        with open("/proc/self/status", encoding="ascii") as fh:
            for line in fh:
                if line.startswith("VmRSS:"):
                    return int(line.split()[1]) / 1024.0
    except OSError:
        pass
    import resource

    return resource.getrusage(resource.RUSAGE_SELF).ru_maxrss / 1024.0


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--slider-events", type=int, default=10_000)
    ap.add_argument("--drags", type=int, default=1_000)
    ap.add_argument("--json", action="store_true", help="print one JSON object")
    args = ap.parse_args(argv)

    from PySide6 import QtCore, QtWidgets

    from bench._window import offscreen_window
    from core.values import clamp_magnitude
    from tests.gui_support import mouse_drag, view_to_widget

    warnings: list[str] = []

    def on_message(kind, context, message):  # noqa: ARG001 - Qt's signature
        if kind in (QtCore.QtMsgType.QtWarningMsg, QtCore.QtMsgType.QtCriticalMsg,
                    QtCore.QtMsgType.QtFatalMsg):
            warnings.append(message)

    QtCore.qInstallMessageHandler(on_message)
    app, win = offscreen_window([], 1400, 900, "soak")
    # the offscreen platform's note at show() ("does not support propagateSizeHints") is not
    # the GUI's: count what the soak itself provokes
    startup_warnings = list(warnings)
    warnings.clear()
    doc = win.doc
    rec = doc.recording
    if rec is None:
        print("gui_soak: the demo session has no recording to draw", file=sys.stderr)
        return 2
    channel = "LO" if "LO" in doc.channels() else doc.channels()[0]
    speech = [k for k, s in enumerate(rec.phones) if doc.preset.label_map(s.label) != "#"]

    def sliders(n: int) -> None:
        """``n`` slider events: strokes of 20 moves on one parameter each."""
        done = 0
        i = 0
        while done < n:
            k = speech[i % len(speech)]
            doc.select(doc.preset.label_map(rec.phones[k].label), channel)
            row = win.panel.rows[PARAMS[i % len(PARAMS)]]
            s = row.slider
            lo, hi = s.minimum(), s.maximum()
            start = s.value()
            s.setSliderDown(True)
            for j in range(min(20, n - done)):
                step = (j % 10) - 5 if j < 10 else 5 - (j % 10)
                s.setValue(max(lo, min(hi, start + 3 * step)))
                app.processEvents()
                done += 1
            s.setSliderDown(False)
            app.processEvents()
            i += 1

    drag_mode = {"mouse": True, "fallbacks": 0, "by_mouse": 0}

    def drags(n: int) -> None:
        """``n`` drags of LO targets (30 pixels up, and back down on the next pass)."""
        plots = win.plots
        cp = plots.plots[channel]
        vb = cp.plot.getViewBox()
        mode = drag_mode
        (x0, x1), _ = vb.viewRange()
        visible = [k for k in speech if x0 < cp.crosses.pos(k).x() < x1]
        for i in range(n):
            k = visible[(7 * i) % len(visible)]
            pos = cp.crosses.pos(k)
            mid, y = pos.x(), pos.y()
            up = (i // len(visible)) % 2 == 0  # up on one pass, back down on the next

            item = cp.crosses.item
            # the mouse, on a cross a press takes: centred on the plot (not pushed off it by
            # earlier drags) and with no nearer one over it
            _, (y0, y1) = vb.viewRange()
            mouse = mode["mouse"] and y0 < y < y1 and cp.crosses.item.cross_at(pos) == k
            if mouse:
                start = view_to_widget(plots, cp.plot, mid, y)
                end = start + QtCore.QPointF(0.0, -30.0 if up else 30.0)  # > drag distance
                mouse_drag(plots.viewport(), start, end, steps=4)
                held = abs(cp.curves.targets[k] - cp.curves.rest) >= clamp_magnitude("T", 1e300)
                if cp.crosses.pos(k).y() == y and not held:  # the events missed it (covered)
                    mode["mouse"] = False
                    mode["fallbacks"] += 1
                else:
                    mode["by_mouse"] += 1
            if not mouse or not mode["mouse"]:
                # the drag's own signals: live moves, then the release that commits
                dy = 3.0 if up else -3.0
                item.moving = k  # what a press on the cross sets while the button is held
                for j in range(1, 5):
                    item.sigDragged.emit(k, mid, y + dy * j / 4)
                    app.processEvents()
                item.moving = None
                item.sigFinished.emit(k)
                app.processEvents()

    t0 = time.perf_counter()
    warm_sliders, warm_drags = args.slider_events // 10, args.drags // 10
    sliders(warm_sliders)
    drags(warm_drags)
    gc.collect()
    app.processEvents()
    after_warmup = rss_mb()
    sliders(args.slider_events - warm_sliders)
    drags(args.drags - warm_drags)
    gc.collect()
    app.processEvents()
    end = rss_mb()
    elapsed = time.perf_counter() - t0
    out = {
        "session": str(doc.path), "slider_events": args.slider_events, "drags": args.drags,
        "undo_steps": doc.undo_stack.count(), "rss_after_warmup_mb": round(after_warmup, 1),
        "rss_end_mb": round(end, 1), "growth_mb": round(end - after_warmup, 1),
        "qt_warnings": len(warnings), "first_warnings": sorted(set(warnings))[:5],
        "startup_warnings": sorted(set(startup_warnings)),
        "drags_by_mouse_events": drag_mode["by_mouse"],
        "elapsed_s": round(elapsed, 1),
    }
    out["meets_target"] = out["growth_mb"] <= GROWTH_MB and not warnings
    doc.undo_stack.setClean()
    win.close()
    QtWidgets.QApplication.processEvents()
    QtCore.qInstallMessageHandler(None)
    if args.json:
        print(json.dumps(out))
    else:
        print(f"GUI soak on {out['session']}: {args.slider_events} slider events, "
              f"{args.drags} drags in {out['elapsed_s']} s ({out['undo_steps']} undo steps)")
        print(f"  RSS after warm-up {out['rss_after_warmup_mb']} MB, at the end "
              f"{out['rss_end_mb']} MB: growth {out['growth_mb']} MB (target <= {GROWTH_MB:g})")
        print(f"  {drag_mode['by_mouse']} of {args.drags} drags by mouse events; the others "
              "through the crosses' drag signals (a cross off the plot or under a nearer one)")
        if not drag_mode["mouse"]:
            print("  note: mouse events stopped reaching the crosses")
        print(f"  Qt warnings: {out['qt_warnings']}"
              + "".join(f"\n    {w}" for w in out["first_warnings"]))
        print("  " + ("OK" if out["meets_target"] else "MISSED"))
    return 0 if out["meets_target"] else 1


if __name__ == "__main__":
    sys.exit(main())
