"""Latency of one drag step of a target in the tokens view, with 200 tokens.

The demo session's HPRC sentence tiled end to end until it holds 200 tokens of AH (three per
sentence; the last tile's extra ones cut away by the query's window, not the count), opened in
the tokens view (:class:`gui.tokens_view.TokensView`) offscreen. A step moves the target line
of AH on LO as a drag does (its ``sigPositionChanged``: T follows, the channel's model curves
are recomputed at the tokens' times and redrawn) and processes the events that repaint the
view. Prints median and p95 wall time (ms) per step.

The peer is the same view drawing each token as a ``PlotDataItem`` of its own (400 items per
plot, data and model), stepped alternately with the view under the same load; the ratio is
printed, with the CPU time per step and the load average. During a drag the model is not
evaluated again: it is linear in the target (:meth:`core.tokens.TokenSet.target_response`),
so both views redraw from the model at the drag's start and its change per mm.

    QT_QPA_PLATFORM=offscreen .venv/bin/python bench/tokens_view.py [--steps N] [--tokens N]
"""

from __future__ import annotations

import argparse
import os
import sys
import time
from pathlib import Path

import numpy as np

os.environ.setdefault("QT_QPA_PLATFORM", "offscreen")
ROOT = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(ROOT))

from gui.tokens_view import EnsembleItems, TokensView  # noqa: E402


class PerTokenItems(EnsembleItems):
    """The peer: one ``PlotDataItem`` per token (the mean and band as in the view)."""

    def __init__(self, plot, token_pen, mean_pen, band, name) -> None:  # noqa: ANN001
        super().__init__(plot, token_pen, mean_pen, band, name)
        self.plot, self.pen = plot, token_pen
        self.items: list = []

    def show(self, times: np.ndarray, curves: np.ndarray, mean: np.ndarray,
             sd: np.ndarray) -> None:
        import pyqtgraph as pg

        super().show(times, curves[:0], mean, sd)
        while len(self.items) < len(curves):
            item = pg.PlotDataItem(pen=self.pen)
            self.plot.addItem(item)
            self.items.append(item)
        for item, y in zip(self.items, curves, strict=False):
            item.setData(times, y)

    def set_visible(self, tokens: bool, bands: bool) -> None:
        super().set_visible(tokens, bands)
        for item in self.items:
            item.setVisible(tokens)


class PeerView(TokensView):
    ensemble = PerTokenItems


def session_with_tokens(n: int) -> tuple[object, list]:
    """The HPRC demo session with its sentence tiled to hold at least ``n`` tokens of AH."""
    from core.session import Session
    from core.tokens import find_tokens
    from tests.recordings import tiled_recording

    session = Session.load(ROOT / "sessions" / "hprc.json")
    pairs, problems = session.load_all()
    if problems:
        raise SystemExit("; ".join(problems))
    ref, rec = pairs[0]
    per = len(find_tokens(session.preset, [(ref.id, rec)], "AH"))
    long = tiled_recording(rec, int(np.ceil(n / per)))
    return session, [(ref, long)]


def step_ms(app: object, view: TokensView, y: float) -> tuple[float, float]:
    """(wall, CPU) ms of one drag step to the repainted view."""
    from PySide6 import QtCore

    t, c = time.perf_counter(), time.process_time()
    view.plots["LO"].target.setValue(y)
    app.processEvents(QtCore.QEventLoop.ProcessEventsFlag.AllEvents)
    return (time.perf_counter() - t) * 1000, (time.process_time() - c) * 1000


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    ap.add_argument("--steps", type=int, default=40)
    ap.add_argument("--tokens", type=int, default=200)
    args = ap.parse_args(argv)
    from gui.app import application
    from gui.document import Document

    app = application()
    views = []
    for kind in (TokensView, PeerView):
        session, pairs = session_with_tokens(args.tokens)
        doc = Document(session, pairs)
        v = kind(doc)
        v.resize(900, 900)
        v.show()
        v.set_query("AH")
        app.processEvents()
        views.append(v)
    n = len(views[0].tokens)
    print(f"{n} tokens of AH in one recording of {pairs[0][1].duration:.0f} s, "
          f"{len(views[0].plots)} channels, window "
          f"{views[0].tokens.times[0] * 1000:.0f}..{views[0].tokens.times[-1] * 1000:.0f} ms")
    ours, peer = [], []
    T0 = views[0].doc.value("AH", "LO", "T")
    for k in range(args.steps):
        y = T0 + 3.0 * np.sin(k / 5)
        ours.append(step_ms(app, views[0], y))
        peer.append(step_ms(app, views[1], y))
    for v in views:  # end the drags as a release does: one undo step each
        v.plots["LO"].target.sigPositionChangeFinished.emit(v.plots["LO"].target)
    ours_a, peer_a = np.array(ours[2:]), np.array(peer[2:])  # (wall, CPU) per step
    med, p95 = np.median(ours_a[:, 0]), np.percentile(ours_a[:, 0], 95)
    pmed, pp95 = np.median(peer_a[:, 0]), np.percentile(peer_a[:, 0], 95)
    print(f"drag step, tokens view (one item per kind): median {med:.1f} ms, p95 {p95:.1f} ms"
          f" (CPU median {np.median(ours_a[:, 1]):.1f} ms)")
    print(f"drag step, peer (one PlotDataItem per token): median {pmed:.1f} ms, "
          f"p95 {pp95:.1f} ms (CPU median {np.median(peer_a[:, 1]):.1f} ms)")
    print(f"ratio peer / view: median {pmed / med:.2f}x, p95 {pp95 / p95:.2f}x")
    print(f"load average {os.getloadavg()[0]:.1f} on {os.cpu_count()} cores")
    assert views[0].doc.undo_stack.count() == 1
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
