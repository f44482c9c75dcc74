"""Latency of one slider step in the GUI: from the slider's new value to the redrawn window.

Opens the demo session (or SESSION) offscreen, selects the most frequent speech phoneme of the
first recording on LO, and sweeps sliders (q_bw, c_fw, k_R, T, dt): each step sets the slider
value as a drag would (slider held down) and then processes the events that repaint the
window, with the acoustic panes (waveform, spectrogram, tiers) shown. Prints median and p95
wall time (ms) per parameter and overall, and the main thread's CPU time per step (what the
step costs when a core is free); the targets are median <= 8 ms and p95 <= 16 ms of wall
time. Then zooms and pans a 30 s recording (the first one tiled end to end) frame by frame,
PASSES times over the same frames: target <= 16 ms per frame at the p95. A frame's time is
the fastest of its passes, what the frame itself costs: on a shared machine a single pass is
slowed at random moments by up to 1.7x (the same code gives a p95 of 13 to 25 ms from one pass
to the next), and the figures of each pass are printed beside it.

Each slider sweep and each pass of the zoom and pan is followed by the same steps or frames
of a peer (:class:`bench._merged_peer.MergedPeer`): the recording drawn the plain pyqtgraph
way, the channels as lanes of one plot with one item per kind. Its figures are taken within
seconds of the window's, under the same load, and the ratio is printed: on this shared
machine the ratio is what compares from one run to the next.

``--lanes`` then times the same slider sweeps with the velocity and acceleration lanes and
the gesture landmarks shown, each right after the sweep without them, and prints both and
their ratio.

    QT_QPA_PLATFORM=offscreen .venv/bin/python bench/gui_latency.py [SESSION] [--steps N]
        [--passes N] [--lanes]
"""

from __future__ import annotations

import argparse
import json
import os
import sys
import time
from collections import Counter
from pathlib import Path

import numpy as np

os.environ.setdefault("QT_QPA_PLATFORM", "offscreen")
sys.path.insert(0, str(Path(__file__).resolve().parents[1]))

PARAMS = ("q_bw", "c_fw", "k_R", "T", "dt")
MEDIAN_MS, P95_MS = 8.0, 16.0
FRAME_MS = 16.0
LONG_S = 30.0


def long_recording(rec: object, seconds: float = LONG_S) -> object:
    """The real recording tiled end to end (channels, audio, phones, words) to ``seconds``."""
    from tests.recordings import tiled_recording

    return tiled_recording(rec, int(np.ceil(seconds / rec.duration)), audio=True)


def vb_width(win: object) -> float:
    """The width (px) of the channel plots' data area."""
    return next(iter(win.plots.plots.values())).plot.getViewBox().width()


def zoom_pan_spans(t0: float, t1: float, frames: int = 60) -> list[tuple[float, float]]:
    """The views of a zoom in from the whole of t0..t1 to 2 s, a pan of 5 s and a zoom out."""
    spans = []
    for k in range(frames):  # zoom from the whole recording to 2 s
        w = (t1 - t0) * (2.0 / (t1 - t0)) ** (k / (frames - 1))
        spans.append((t0 + 0.5 * (t1 - t0 - w), t0 + 0.5 * (t1 - t0 + w)))
    a, b = spans[-1]
    spans += [(a + d, b + d) for d in np.linspace(0, 5.0, frames)]  # pan 5 s
    spans += spans[:frames][::-1]  # zoom out
    return spans


def rest(app: object) -> None:
    """Let the window's deferred work (timers of 30 to 150 ms) run before the peer is timed,
    so that neither is timed doing the other's work."""
    from PySide6 import QtCore

    end = time.perf_counter() + 0.3
    while time.perf_counter() < end:
        app.processEvents(QtCore.QEventLoop.ProcessEventsFlag.AllEvents)
        time.sleep(0.01)


def zoom_pan_frames(app: object, win: object, peer: object) -> tuple[list[float], list[float]]:
    """Wall time (ms) of each frame of a zoom in, a pan and a zoom out of the whole view,
    the acoustic panes included (their recompute when the view rests is timed too), and then
    of the same frames of ``peer`` (:class:`bench._merged_peer.MergedPeer`)."""
    from PySide6 import QtCore

    vb = next(iter(win.plots.plots.values())).plot.getViewBox()
    rec = win.doc.recording
    spans = zoom_pan_spans(float(rec.t0), float(rec.end))
    out, theirs = [], []
    for x0, x1 in spans:
        t = time.perf_counter()
        vb.setXRange(x0, x1, padding=0)
        app.processEvents(QtCore.QEventLoop.ProcessEventsFlag.AllEvents)
        out.append((time.perf_counter() - t) * 1000)
    t = time.perf_counter()
    win.plots.acoustic.recompute()
    app.processEvents(QtCore.QEventLoop.ProcessEventsFlag.AllEvents)
    out.append((time.perf_counter() - t) * 1000)
    rest(app)
    for x0, x1 in spans:
        t = time.perf_counter()
        peer.frame(x0, x1)
        theirs.append((time.perf_counter() - t) * 1000)
    rest(app)
    return out, theirs


def sweep(app: object, win: object, phoneme: str, channel: str, name: str, steps: int,
          stroke: int) -> tuple[list[float], list[float], list[float]]:
    """Drag parameter ``name``'s slider through ``steps`` values (one undo step): the wall
    and main-thread CPU time (ms) of each step but the first three, and the values set."""
    from PySide6 import QtCore

    doc = win.doc
    slider = win.panel.rows[name].slider
    lo, hi = slider.minimum(), slider.maximum()
    start = slider.value()
    path = np.clip(start + np.round(40 * np.sin(np.linspace(0, 4 * np.pi, steps))),
                   lo, hi).astype(int)
    slider.setSliderDown(True)  # a drag: one undo step
    win.panel.rows[name].stroke = stroke
    times, cpu, values = [], [], []
    for k, pos in enumerate(path):
        if pos == slider.value():
            pos = pos + (1 if pos < hi else -1)
        t0 = time.perf_counter()
        c0 = time.thread_time()
        slider.setValue(int(pos))
        app.processEvents(QtCore.QEventLoop.ProcessEventsFlag.AllEvents)
        dt = time.perf_counter() - t0
        if k >= 3:  # the first steps warm caches
            times.append(dt * 1000)
            cpu.append((time.thread_time() - c0) * 1000)
        values.append(doc.value(phoneme, channel, name))
    slider.setSliderDown(False)
    rest(app)  # what the window deferred (the preview, the error tables) runs now
    return times, cpu, values


def lanes_latency(app: object, win: object, phoneme: str, channel: str, steps: int
                  ) -> dict[str, float]:
    """Slider steps with the velocity and acceleration lanes and the gesture landmarks
    shown, each parameter's sweep right after the same sweep with them hidden (the peer:
    the same window, under the same load)."""
    on_ms: list[float] = []
    off_ms: list[float] = []
    for k, name in enumerate(PARAMS):
        for shown, into in ((False, off_ms), (True, on_ms)):
            win.plots.set_lanes(v=shown, a=shown)
            win.plots.set_landmarks(shown)
            rest(app)
            into += sweep(app, win, phoneme, channel, name, steps, 20_000 + 2 * k + shown)[0]
    win.plots.set_lanes(v=False, a=False)
    win.plots.set_landmarks(False)
    return {"median_ms": float(np.median(on_ms)), "p95_ms": float(np.percentile(on_ms, 95)),
            "off_median_ms": float(np.median(off_ms)),
            "off_p95_ms": float(np.percentile(off_ms, 95)),
            "lanes": len(win.plots.plots) * 2,
            "ratio": float(np.median(on_ms) / np.median(off_ms))}


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("session", nargs="?", help="session file (default: the demo session)")
    ap.add_argument("--steps", type=int, default=120, help="slider steps per parameter")
    ap.add_argument("--passes", type=int, default=5, help="passes of the zoom and pan")
    ap.add_argument("--lanes", action="store_true",
                    help="also time the slider steps with the velocity and acceleration "
                         "lanes and the gesture landmarks shown")
    ap.add_argument("--json", action="store_true", help="print one JSON object")
    args = ap.parse_args(argv)

    from PySide6 import QtWidgets

    from bench._merged_peer import MergedPeer
    from bench._window import offscreen_window

    app, win = offscreen_window([args.session] if args.session else [], 1600, 1000, "bench")
    doc = win.doc
    rec = doc.recording
    if rec is None:
        print("gui_latency: the session has no recording to draw", file=sys.stderr)
        return 2
    counts = Counter(doc.preset.label_map(s.label) for s in rec.phones)
    counts.pop("#", None)
    phoneme = counts.most_common(1)[0][0]
    channel = "LO" if "LO" in doc.channels() else doc.channels()[0]
    doc.select(phoneme, channel)
    app.processEvents()
    peer = MergedPeer(app, win)

    per: dict[str, list[float]] = {}
    per_cpu: dict[str, list[float]] = {}
    peer_ms: list[float] = []
    for name in PARAMS:
        before = doc.preset.copy()  # the peer replays the sweep's values from here
        times, cpu, values = sweep(app, win, phoneme, channel, name, args.steps,
                                   10_000 + len(per))
        for k, v in enumerate(values):  # the same steps, drawn the plain way
            before.set(phoneme, channel, name, v)
            t1 = time.perf_counter()
            peer.step(channel, before)
            if k >= 3:
                peer_ms.append((time.perf_counter() - t1) * 1000)
        per[name] = times
        per_cpu[name] = cpu
    all_ms = np.concatenate([np.asarray(v) for v in per.values()])
    cpu_ms = np.concatenate([np.asarray(v) for v in per_cpu.values()])
    out = {
        "session": str(doc.path), "recording": str(getattr(rec, "path", "")),
        "phoneme": phoneme, "channel": channel, "frames": int(len(rec.times)),
        "segments": len(rec.phones), "channels": len(doc.channels()),
        "per_param": {k: {"median_ms": float(np.median(v)), "p95_ms": float(np.percentile(v, 95))}
                      for k, v in per.items()},
        "median_ms": float(np.median(all_ms)), "p95_ms": float(np.percentile(all_ms, 95)),
        "cpu_median_ms": float(np.median(cpu_ms)), "cpu_p95_ms": float(np.percentile(cpu_ms, 95)),
        "peer_median_ms": float(np.median(peer_ms)),
        "peer_p95_ms": float(np.percentile(peer_ms, 95)),
        "load_average_1min": os.getloadavg()[0] if hasattr(os, "getloadavg") else None,
        "undo_steps": doc.undo_stack.count(),
    }
    out["meets_target"] = out["median_ms"] <= MEDIAN_MS and out["p95_ms"] <= P95_MS
    out["peer_ratio"] = out["median_ms"] / out["peer_median_ms"]
    peer.close()
    if args.lanes:
        out["with_lanes"] = lanes_latency(app, win, phoneme, channel, args.steps)
    out["acoustic_panes"] = win.plots.acoustic is not None and win.plots.acoustic.has_audio()
    # zoom and pan of a 30 s recording (the real one tiled), the acoustic panes shown
    doc.undo_stack.setClean()
    ref = doc.pairs[doc.current][0]
    doc.reset(doc.session, [(ref, long_recording(rec))])
    for _ in range(5):
        app.processEvents()
    heights = [cp.plot.getViewBox().height() for cp in win.plots.plots.values()]
    if min(heights, default=0.0) < 20:  # what is timed must be what a user sees
        print(f"gui_latency: the channel plots are not laid out (heights {heights} px)",
              file=sys.stderr)
        return 2
    peer = MergedPeer(app, win)
    both = [zoom_pan_frames(app, win, peer) for _ in range(max(args.passes, 1))]
    peer.close()
    passes = np.asarray([ours for ours, _ in both])
    frames = passes.min(axis=0)  # each frame's fastest pass
    peer_frames = np.asarray([theirs for _, theirs in both]).min(axis=0)
    out["zoom_pan"] = {"duration_s": float(doc.recording.duration),
                       "plot_px": [round(vb_width(win)),
                                   round(min(heights))],
                       "passes": len(passes),
                       "median_ms": float(np.median(frames)),
                       "p95_ms": float(np.percentile(frames, 95)),
                       "max_ms": float(frames.max()),
                       "pass_median_ms": np.median(passes, axis=1).tolist(),
                       "pass_p95_ms": np.percentile(passes, 95, axis=1).tolist(),
                       "peer_median_ms": float(np.median(peer_frames)),
                       "peer_p95_ms": float(np.percentile(peer_frames, 95))}
    out["zoom_pan"]["peer_ratio_p95"] = out["zoom_pan"]["p95_ms"] / out["zoom_pan"]["peer_p95_ms"]
    out["zoom_pan"]["meets_target"] = out["zoom_pan"]["p95_ms"] <= FRAME_MS
    win.close()
    QtWidgets.QApplication.processEvents()
    if args.json:
        print(json.dumps(out))
    else:
        print(f"GUI slider latency on {out['recording']} ({out['frames']} frames, "
              f"{out['segments']} segments, {out['channels']} channel plots), "
              f"phoneme {phoneme} on {channel}:")
        for k, v in out["per_param"].items():
            print(f"  {k:5s} median {v['median_ms']:6.2f} ms   p95 {v['p95_ms']:6.2f} ms")
        print(f"  all   median {out['median_ms']:6.2f} ms   p95 {out['p95_ms']:6.2f} ms   "
              f"(target: median <= {MEDIAN_MS:g}, p95 <= {P95_MS:g}) "
              f"{'OK' if out['meets_target'] else 'MISSED'}")
        print(f"  main-thread CPU per step: median {out['cpu_median_ms']:.2f} ms, p95 "
              f"{out['cpu_p95_ms']:.2f} ms (wall minus CPU = waiting for a core; load "
              f"average {out['load_average_1min']:.1f})")
        print(f"  peer (plain pyqtgraph, merged items, the same steps): median "
              f"{out['peer_median_ms']:.2f} ms, p95 {out['peer_p95_ms']:.2f} ms; ratio of the "
              f"medians {out['peer_ratio']:.2f}")
        if "with_lanes" in out:
            w = out["with_lanes"]
            print(f"  with velocity and acceleration lanes ({w['lanes']}) and the landmarks "
                  f"shown: median {w['median_ms']:.2f} ms, p95 {w['p95_ms']:.2f} ms; the same "
                  f"sweeps without them: median {w['off_median_ms']:.2f} ms, p95 "
                  f"{w['off_p95_ms']:.2f} ms; ratio of the medians {w['ratio']:.2f}")
        z = out["zoom_pan"]
        print(f"zoom/pan of a {z['duration_s']:.1f} s recording with waveform and spectrogram "
              f"({len(heights)} channel plots of {z['plot_px'][0]} x {z['plot_px'][1]} px), "
              f"{len(passes[0])} frames, each its fastest of {z['passes']} passes: "
              f"median {z['median_ms']:.2f} ms, p95 {z['p95_ms']:.2f} ms, max "
              f"{z['max_ms']:.2f} ms per frame (target: p95 <= {FRAME_MS:g}) "
              f"{'OK' if z['meets_target'] else 'MISSED'}")
        print("  single passes: median " + ", ".join(f"{v:.1f}" for v in z["pass_median_ms"])
              + " ms; p95 " + ", ".join(f"{v:.1f}" for v in z["pass_p95_ms"]) + " ms")
        print(f"  peer (plain pyqtgraph, merged items, the same frames): median "
              f"{z['peer_median_ms']:.2f} ms, p95 {z['peer_p95_ms']:.2f} ms; ratio of the "
              f"p95s {z['peer_ratio_p95']:.2f}")
    return 0


if __name__ == "__main__":
    sys.exit(main())
