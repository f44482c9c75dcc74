"""Export of the plots as a figure a journal can use: drawn with matplotlib from the same
curves as the window (:mod:`gui.curves`, the model in :mod:`core.model`), as vector SVG or
PDF (clipped to their axes, with axes, units and a legend) or as PNG, under the word tier
(when the recording has words) and the phone tier, as in the window. A target outside its
bounds is red, as in the window (the same check, :func:`gui.targets.outside_bounds`).

Only the span and the channels shown in the window are drawn.
"""

from __future__ import annotations

from pathlib import Path

import numpy as np

from core.files import atomic_write
from core.params import CHANNELS

from .curves import channel_curves, segments_of
from .document import Document
from .plot_items import TARGET_OUT_PEN
from .targets import outside_bounds

FORMATS = {".svg": "svg", ".pdf": "pdf", ".png": "png"}
DATA, MODEL, PROPOSAL, SELECTED = "#282828", "#005ab5", "#aa3377", "#e68c00"
#: a target outside its bounds: the window's red
OUTSIDE = TARGET_OUT_PEN.color().name()


def _tier_row(ax: object, segs: list, x0: float, x1: float,
              name: str) -> list[tuple[object, float]]:
    """The labels of ``segs`` (the phones, the words) as a tier over the plots, Praat's way:
    a boundary at each segment's edges and its label centred in the part of it in view, the
    tier's ``name`` beside it. Returns (label, segment width)."""
    ax.set_ylim(0, 1)
    ax.set_yticks([])
    ax.tick_params(bottom=False, labelbottom=False)
    for side in ("left", "right", "top", "bottom"):
        ax.spines[side].set_color("0.6")
    out = []
    for s in segs:
        a, b = max(s.start, x0), min(s.end, x1)
        ax.axvline(s.start, color="0.45", lw=0.5)
        out.append((ax.text(0.5 * (a + b), 0.5, s.label, ha="center", va="center",
                            fontsize=7, clip_on=True), b - a))
    ax.set_ylabel(name, fontsize=7, rotation=0, ha="right", va="center")
    return out


def _drop_crowded(ax: object, labels: list[tuple[object, float]]) -> None:
    """Leave out the labels wider than their segment (as the window does; a tooltip is no
    use on paper)."""
    renderer = ax.figure.canvas.get_renderer()
    px_per_s = ax.transData.transform((1.0, 0.0))[0] - ax.transData.transform((0.0, 0.0))[0]
    for text, width in labels:
        if text.get_window_extent(renderer).width + 2 > width * px_per_s:
            text.remove()


def export_figure(doc: Document, path: str | Path, channels: list[str],
                  span: tuple[float, float] | None = None) -> None:
    """Write ``channels`` of the current recording over ``span`` (s) to ``path`` (the
    format from its suffix: .svg, .pdf, .png). ValueError for another suffix or nothing to
    draw."""
    from matplotlib.backends.backend_agg import FigureCanvasAgg
    from matplotlib.figure import Figure

    path = Path(path)
    fmt = FORMATS.get(path.suffix.lower())
    if fmt is None:
        raise ValueError(f"unknown figure format {path.suffix!r} (use .svg, .pdf or .png)")
    rec = doc.recording
    if rec is None or not channels:
        raise ValueError("there is no recording to draw")
    x0, x1 = span if span is not None else (float(rec.t0), float(rec.end))
    # the segments in the span, with their index in the recording (the window shades the
    # odd ones: so does the figure, wherever its span starts)
    shown = [(k, s) for k, s in enumerate(segments_of(rec)) if s.end > x0 and s.start < x1]
    segs = [s for _, s in shown]
    words = [w for w in rec.words if w.label.strip() and w.end > x0 and w.start < x1]
    tiers = [("words", words)] if words else []
    tiers.append(("phones", segs))
    # inches: the tier rows, the plots, the legend
    height = 1.1 + 0.2 * len(tiers) + 1.45 * len(channels)
    fig = Figure(figsize=(7.0, height))
    FigureCanvasAgg(fig)  # a renderer, to measure the labels
    panes = list(fig.subplots(len(tiers) + len(channels), 1, sharex=True, gridspec_kw={
        "height_ratios": [0.18] * len(tiers) + [1.0] * len(channels)}))
    axes = panes[len(tiers):]
    labels = [(ax, _tier_row(ax, segments, x0, x1, name))
              for ax, (name, segments) in zip(panes, tiers, strict=False)]
    for ax, ch in zip(axes, channels, strict=True):
        c = channel_curves(doc.preset, rec, ch, selected=doc.phoneme, with_rd=False)
        for k, s in shown:
            if k % 2:
                ax.axvspan(s.start, s.end, color="0.5", alpha=0.08, lw=0)
            ax.axvline(s.start, color="0.6", lw=0.4)
        ax.axhline(c.rest, color="0.6", lw=0.6, ls="--", label="rest")
        if len(c.dom_x):
            ax.plot(c.dom_x, c.dom_y, color=MODEL, lw=0.6, ls=":", alpha=0.8,
                    label="dominance \u00d7 target (T\u00b7D + rest)")
        if c.observed is not None:
            ax.plot(c.times, c.observed, color=DATA, lw=1.0, label="recorded")
        ax.plot(c.times, c.model, color=MODEL, lw=1.4, label="model (F + rest)")
        sel = np.asarray([ph == doc.phoneme for ph in c.phonemes], dtype=bool)
        why = {ph: outside_bounds(doc, ph, ch) for ph in set(c.phonemes)}
        out = np.asarray([bool(why[ph]) for ph in c.phonemes], dtype=bool)
        if len(c.t_i):
            ax.plot(c.t_i[~sel & ~out], c.targets[~sel & ~out], "x", color=MODEL, ms=5,
                    mew=1.2, label="targets")
            for mask, colour, ms, mew, label in (
                    (sel & ~out, SELECTED, 6, 1.5, f"targets of {doc.phoneme}"),
                    (~sel & out, OUTSIDE, 5, 1.2, "targets outside their bounds"),
                    (sel & out, OUTSIDE, 6, 1.5, "targets outside their bounds")):
                if mask.any():
                    ax.plot(c.t_i[mask], c.targets[mask], "x", color=colour, ms=ms, mew=mew,
                            label=label)
        if doc.proposal_preset is not None:
            pc = channel_curves(doc.proposal_preset, rec, ch, preset_only=True)
            ax.plot(pc.times, pc.model, color=PROPOSAL, lw=1.3, ls="--",
                    label="refinement proposal")
        inside = (c.times >= x0) & (c.times <= x1)
        vals = [c.model[inside]] + ([c.observed[inside]] if c.observed is not None else [])
        v = np.concatenate(vals)
        v = v[np.isfinite(v)]
        if v.size:
            pad = 0.08 * max(float(v.max() - v.min()), 1e-3)
            ax.set_ylim(float(v.min()) - pad, float(v.max()) + pad)
        ax.set_ylabel(f"{ch} (mm)", fontsize=8)
        ax.set_title(CHANNELS.get(ch, ""), fontsize=7, loc="right", pad=2, color="0.35")
        ax.tick_params(labelsize=7)
    axes[-1].set_xlim(x0, x1)
    axes[-1].set_xlabel("time (s)", fontsize=8)
    legend: dict[str, object] = {}  # every entry once, whichever channel has it
    for ax in axes:
        for handle, label in zip(*ax.get_legend_handles_labels(), strict=True):
            legend.setdefault(label, handle)
    names, handles = list(legend), list(legend.values())
    fig.legend(handles, names, loc="lower center", ncol=min(len(names), 4), fontsize=7,
               frameon=False, bbox_to_anchor=(0.5, 0.0))
    fig.suptitle(rec.path.name, fontsize=9)
    rows = -(-len(names) // 4)
    fig.tight_layout(rect=(0, (0.12 + 0.16 * rows) / height, 1, 1), h_pad=0.6)
    for ax, texts in labels:
        _drop_crowded(ax, texts)
    with atomic_write(path, "wb") as fh:  # the folder's checks, and no half-written file
        fig.savefig(fh, format=fmt, dpi=200)
