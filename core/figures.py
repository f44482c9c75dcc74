"""The behaviours of figures 1-4 of Cosi et al. (2002), drawn from the model (matplotlib).

Each figure is computed by :mod:`core.model`; the values are illustrative, chosen to show the
behaviour each figure of the paper describes, not fitted to data.
"""

from __future__ import annotations

from pathlib import Path

import numpy as np

from . import model
from .files import atomic_write
from .params import DEFAULTS


def _params(n: int, **over) -> dict[str, np.ndarray]:
    p = {k: np.full(n, float(v)) for k, v in DEFAULTS.items()}
    for k, v in over.items():
        p[k] = np.broadcast_to(np.asarray(v, dtype=float), (n,)).copy()
    return p


def _edges(durations) -> tuple[np.ndarray, np.ndarray]:
    e = np.concatenate([[0.0], np.cumsum(durations)])
    return e[:-1], e[1:]


def _panel(ax, t, start, end, p, labels, *, resistance=True, shape=True, title="",
           show_rd=False):
    comp = model.components(t, start, end, p)
    f = model.evaluate(t, start, end, p, resistance=resistance, shape=shape)
    colours = ["tab:blue", "tab:orange", "tab:green", "tab:purple", "tab:brown"]
    for i, lab in enumerate(labels):
        c = colours[i % len(colours)]
        d = comp["RD"][i] if (show_rd and resistance) else comp["D"][i]
        ax.plot(t * 1000, d, ":", color=c, lw=1.4,
                label=f"{'R·D' if (show_rd and resistance) else 'D'} /{lab}/" if i < 3 else None)
        ax.axvspan(start[i] * 1000, end[i] * 1000, color=c, alpha=0.06)
        ax.text((start[i] + end[i]) * 500, 0.985, f"/{lab}/", ha="center", va="top",
                color=c, fontsize=9, transform=ax.get_xaxis_transform())
    ax.plot(t * 1000, f, "k-", lw=2, label="F(t)")
    ax.plot(comp["t_i"] * 1000, p["T"], "kx", ms=9, mew=2, label="targets")
    ax.set_title(title, fontsize=10)
    ax.set_xlabel("time (ms)")
    ax.set_ylim(-0.05, 1.18)
    ax.grid(alpha=0.3)
    return f


def _save(fig, path: Path, title: str | None = None, legend_from=None) -> None:
    """``legend_from``: an axes whose legend goes below the panels, where it covers nothing."""
    import matplotlib.pyplot as plt

    if title:
        fig.suptitle(title, fontsize=10)
    if legend_from is not None:
        handles, labels = legend_from.get_legend_handles_labels()
        fig.legend(handles, labels, loc="lower center", ncol=len(labels), fontsize=8,
                   frameon=False)
        fig.tight_layout(rect=(0, 0.07, 1, 1))
    else:
        fig.tight_layout()
    try:
        with atomic_write(path, "wb") as fh:
            fig.savefig(fh, dpi=120, format=Path(path).suffix.lstrip(".") or "png")
    finally:
        plt.close(fig)


def figure_1(path: Path) -> None:
    """Three overlapping dominances (eq. 1) and the trajectory they make (eq. 2)."""
    import matplotlib.pyplot as plt

    start, end = _edges([0.12, 0.12, 0.12])
    p = _params(3, T=[0.2, 0.95, 0.45], q_bw=[25, 14, 30], q_fw=[18, 22, 15])
    t = np.linspace(-0.05, 0.41, 600)
    fig, ax = plt.subplots(figsize=(7, 3.6))
    _panel(ax, t, start, end, p, ["V1", "C", "V2"], resistance=False, shape=False,
           title="Fig. 1 - dominance functions (dotted) and the resulting parameter curve")
    ax.set_ylabel("parameter value / dominance")
    ax.legend(fontsize=8, loc="upper right")
    _save(fig, path)


def figure_2(path: Path) -> None:
    """Two phonemes with different c (eq. 3) at high, medium and low speech rate."""
    import matplotlib.pyplot as plt

    fig, axes = plt.subplots(1, 3, figsize=(12, 3.6), sharey=True)
    for ax, (name, dur) in zip(axes, [("high", 0.07), ("medium", 0.14), ("low", 0.28)],
                               strict=True):
        start, end = _edges([dur, dur])
        # both dominances fall to one half 60 ms from their targets
        q = [np.log(2) / 0.06**0.5, np.log(2) / 0.06**2.5]
        p = _params(2, T=[0.9, 0.1], q_bw=q, q_fw=q, c_bw=[0.5, 2.5], c_fw=[0.5, 2.5])
        t = np.linspace(-0.1, 2 * dur + 0.1, 500)
        _panel(ax, t, start, end, p, ["c=0.5", "c=2.5"], resistance=False, shape=False,
               title=f"{name} speech rate ({dur * 1000:.0f} ms phones)")
    axes[0].set_ylabel("parameter value / dominance")
    _save(fig, path, "Fig. 2 - a peaked (c < 1) and a flat-topped (c > 1) dominance at three rates",
          legend_from=axes[0])


def figure_3(path: Path) -> None:
    """High-amplitude, close dominances without (a) and with (b) resistance, k_R = 1."""
    import matplotlib.pyplot as plt

    start, end = _edges([0.07, 0.07, 0.07, 0.07])
    p = _params(4, T=[1.0, 0.0, 1.0, 0.0], q_bw=12, q_fw=12, k_R=1.0)
    t = np.linspace(-0.05, 0.33, 600)
    fig, axes = plt.subplots(1, 2, figsize=(11, 3.6), sharey=True)
    f_a = _panel(axes[0], t, start, end, p, ["a", "p", "a", "p"], resistance=False,
                 shape=False, title="(a) without resistance: the targets are not reached")
    f_b = _panel(axes[1], t, start, end, p, ["a", "p", "a", "p"], shape=False, show_rd=True,
                 title="(b) with resistance, k_R = 1: /p/ closes")
    for ax, f in zip(axes, (f_a, f_b), strict=True):
        i = np.argmin(np.abs(t - 0.105))
        # the text above every curve (they stay below 1), under the phone labels
        ax.set_ylim(-0.05, 1.42)
        ax.annotate(f"F at /p/ = {f[i]:.2f}", (105, f[i]), (112, 1.2),
                    arrowprops={"arrowstyle": "->", "color": "0.3"}, fontsize=9,
                    bbox={"boxstyle": "round,pad=0.2", "fc": "white", "ec": "0.7"})
    axes[0].set_ylabel("lip opening (normalised)")
    _save(fig, path, "Fig. 3 - temporal resistance lets bilabials reach their target at a "
          "fast rate", legend_from=axes[0])


def figure_4(path: Path) -> None:
    """The shape function (eq. 5): a slope next to a target, and a fall-then-slow release."""
    import matplotlib.pyplot as plt

    fig, axes = plt.subplots(1, 2, figsize=(11, 3.6))
    start, end = _edges([0.15, 0.15, 0.15])
    t = np.linspace(-0.05, 0.5, 600)
    base = dict(T=[0.15, 0.85, 0.15], q_bw=10, q_fw=10, k_R=1.0)
    p_plain = _params(3, **base)
    p_slope = _params(3, **base, b_fw=[0, 0.6, 0], p_fw=[1, 1.0, 1], b_bw=[0, 0.6, 0],
                      p_bw=[1, 1.0, 1])
    ax = axes[0]
    ax.plot(t * 1000, model.evaluate(t, start, end, p_plain), color="0.6", lw=1.5,
            label="S = 1")
    _panel(ax, t, start, end, p_slope, ["l", "u", "l"],
           title="(a) b = 0.6, p = 1 on /u/: a slope next to the target")
    ax.legend(fontsize=8, loc="upper right")
    ax = axes[1]
    start2, end2 = _edges([0.2, 0.35])
    t2 = np.linspace(-0.05, 0.6, 600)
    base2 = dict(T=[0.9, 0.05], q_bw=[6, 6], q_fw=[6, 6], k_R=[1.0, 1.0])
    p2_plain = _params(2, **base2)
    p2 = _params(2, **base2, b_fw=[-0.7, 0], p_fw=[0.4, 1])
    ax.plot(t2 * 1000, model.evaluate(t2, start2, end2, p2_plain), color="0.6", lw=1.5,
            label="S = 1")
    _panel(ax, t2, start2, end2, p2, ["u", "rest"],
           title="(b) b_fw = -0.7, p_fw = 0.4 on /u/: strong fall-off, then slow release")
    ax.legend(fontsize=8, loc="upper right")
    axes[0].set_ylabel("parameter value")
    _save(fig, path, "Fig. 4 - the shape function")


FIGURES = {
    "fig1_dominances.png": figure_1,
    "fig2_exponents_and_rate.png": figure_2,
    "fig3_resistance.png": figure_3,
    "fig4_shape.png": figure_4,
}


def write_all(out_dir: str | Path) -> list[Path]:
    """Write the four figures as PNGs into ``out_dir``; returns their paths."""
    import matplotlib

    matplotlib.use("Agg")
    out = Path(out_dir)
    out.mkdir(parents=True, exist_ok=True)
    paths = []
    for name, fn in FIGURES.items():
        fn(out / name)
        paths.append(out / name)
    return paths
