"""Latency of dragging a label boundary in the GUI: from the mouse's move to the redrawn
window.

Opens the demo session (or SESSION) offscreen with the acoustic panes shown, zooms to the
first recording's first second, and drags the phone boundary nearest the middle of the view
to and fro with the left button held (real mouse events on the tier pane, Shift held so that
every step moves it by the mouse's own distance), for STEPS moves. Each move previews the new
labels: the tiers, the boundaries across the panes, the bands and every channel's model
curve are redrawn (the model is driven by the phones). Prints the median and p95 wall time
(ms) per move and the main thread's CPU time; the target is a median <= 16 ms.

The peer, timed right after under the same load, is the same recording drawn the plain
pyqtgraph way (:class:`bench._merged_peer.MergedPeer`: the channels as lanes of one plot,
one item per kind of curve) given the same moved labels at each step: every channel's curves
recomputed (:func:`gui.curves.channel_curves`) and its merged items set again. The ratio of
the medians is printed: on this shared machine it is what compares from one run to the next.

    QT_QPA_PLATFORM=offscreen .venv/bin/python bench/label_drag.py [SESSION] [--steps N]
"""

from __future__ import annotations

import argparse
import json
import os
import sys
import time
from pathlib import Path
from typing import Any

import numpy as np

os.environ.setdefault("QT_QPA_PLATFORM", "offscreen")
sys.path.insert(0, str(Path(__file__).resolve().parents[1]))

MEDIAN_MS = 16.0


def _peer_class() -> Any:
    from bench._merged_peer import MergedPeer
    from gui.curves import ChannelCurves, channel_curves

    class RelabelledPeer(MergedPeer):
        """The merged peer, drawing a recording given to it (the labels being dragged)."""

        recording: Any = None

        def _curves(self, channel: str, preset: Any = None) -> ChannelCurves:
            rec = self.recording if self.recording is not None else self.doc.recording
            c = channel_curves(preset or self.doc.preset, rec, channel,
                               selected=self.doc.phoneme, with_rd=False)
            self.curves[channel] = c
            return c

        def relabel(self, recording: Any) -> None:
            from PySide6 import QtCore

            self.recording = recording
            for ch in self.channels:
                self._curves(ch)
            self._set_all()
            self.app.processEvents(QtCore.QEventLoop.ProcessEventsFlag.AllEvents)

    return RelabelledPeer


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("session", nargs="?", help="session file (default: the demo session)")
    ap.add_argument("--steps", type=int, default=120, help="mouse moves of the drag")
    ap.add_argument("--json", action="store_true", help="print one JSON object")
    args = ap.parse_args(argv)

    from PySide6 import QtCore

    from bench._window import offscreen_window
    from core.label_edits import PHONES, Tiers
    from tests.gui_support import mouse_move_gap_s, send_mouse, view_to_widget

    app, win = offscreen_window([args.session] if args.session else [], 1600, 1000, "bench")
    doc = win.doc
    rec = doc.recording
    if rec is None or win.plots.acoustic is None or not rec.phones:
        print("label_drag: the session's first recording has no phones to drag",
              file=sys.stderr)
        return 2
    x0, x1 = float(rec.t0), float(min(rec.end, rec.t0 + 1.0))
    for cp in win.plots.plots.values():
        cp.plot.getViewBox().setXRange(x0, x1, padding=0)
    for _ in range(5):
        app.processEvents()
    tiers = Tiers.of(rec)
    inner = tiers.boundaries(PHONES)[1:-1]
    t = float(inner[np.argmin(np.abs(inner - 0.5 * (x0 + x1)))])
    plot = win.plots.acoustic.tier_plot
    port = win.plots.viewport()
    start = view_to_widget(win.plots, plot, t, 0.5)
    step_px = max(1.0, 0.25 * (view_to_widget(win.plots, plot, t + 0.01, 0.5).x() - start.x()))
    offsets = np.round(12 * np.sin(np.linspace(0, 6 * np.pi, args.steps))) * step_px
    left, none = QtCore.Qt.MouseButton.LeftButton, QtCore.Qt.MouseButton.NoButton
    shift = QtCore.Qt.KeyboardModifier.ShiftModifier
    gap = mouse_move_gap_s()
    Move = QtCore.QEvent.Type.MouseMove
    send_mouse(port, Move, start, none, shift)
    send_mouse(port, QtCore.QEvent.Type.MouseButtonPress, start, left, shift)
    app.processEvents()
    wall, cpu, shown = [], [], []
    for k, dx in enumerate(offsets):
        time.sleep(gap)  # pyqtgraph takes a mouse's moves, not a flood
        p = start + QtCore.QPointF(float(dx) + (0.5 if k % 2 else 0.0), 0.0)
        t0, c0 = time.perf_counter(), time.thread_time()
        send_mouse(port, Move, p, left, shift)
        app.processEvents(QtCore.QEventLoop.ProcessEventsFlag.AllEvents)
        if k >= 3:  # the first moves warm caches
            wall.append((time.perf_counter() - t0) * 1000)
            cpu.append((time.thread_time() - c0) * 1000)
        shown.append(doc.recording)
    send_mouse(port, QtCore.QEvent.Type.MouseButtonRelease, start, none, shift)
    app.processEvents()
    moved = len({r.phones[next(i for i, s in enumerate(r.phones) if s.end > t - 0.05)].end
                 for r in shown})
    time.sleep(0.3)
    for _ in range(5):
        app.processEvents()
    peer = _peer_class()(app, win)
    peer_ms = []
    for k, r in enumerate(shown):
        t1 = time.perf_counter()
        peer.relabel(r)
        if k >= 3:
            peer_ms.append((time.perf_counter() - t1) * 1000)
    peer.close()
    out = {
        "session": str(doc.path), "recording": str(rec.path), "boundary_s": t,
        "channels": len(win.plots.plots), "segments": len(rec.phones),
        "moves": len(wall), "distinct_positions": moved,
        "median_ms": float(np.median(wall)), "p95_ms": float(np.percentile(wall, 95)),
        "cpu_median_ms": float(np.median(cpu)), "cpu_p95_ms": float(np.percentile(cpu, 95)),
        "peer_median_ms": float(np.median(peer_ms)),
        "peer_p95_ms": float(np.percentile(peer_ms, 95)),
        "undo_steps": doc.undo_stack.count(),
        "load_average_1min": os.getloadavg()[0] if hasattr(os, "getloadavg") else None,
    }
    out["peer_ratio"] = out["median_ms"] / out["peer_median_ms"]
    out["meets_target"] = out["median_ms"] <= MEDIAN_MS
    if args.json:
        print(json.dumps(out))
    else:
        print(f"label drag on {Path(out['recording']).name}: boundary at {t:.3f} s, "
              f"{out['channels']} channel plots, {out['moves']} moves "
              f"({out['distinct_positions']} positions), {out['undo_steps']} undo step(s)")
        print(f"  window  median {out['median_ms']:.1f} ms  p95 {out['p95_ms']:.1f} ms  "
              f"(main-thread CPU median {out['cpu_median_ms']:.1f} ms)  "
              f"target median <= {MEDIAN_MS:g} ms: "
              f"{'met' if out['meets_target'] else 'NOT met'}")
        print(f"  peer    median {out['peer_median_ms']:.1f} ms  p95 {out['peer_p95_ms']:.1f} ms"
              f"  (plain pyqtgraph, merged lanes)  window/peer {out['peer_ratio']:.2f}")
        print(f"  load average {out['load_average_1min']}")
    return 0


if __name__ == "__main__":
    sys.exit(main())
