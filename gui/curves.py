"""What each plot draws, computed by core: recorded curve, model curve, dominances, targets.

No model formula lives here: the numbers come from :func:`core.model.components` on the
parameter arrays of :meth:`core.preset.Preset.segment_params`; this module only shifts them by
the recording's rest value (the model's targets are displacements from rest) and packs the
per-segment curves into one NaN-separated array per plot, drawn as a single item
(:class:`gui.time_curve.TimeCurve`).
"""

from __future__ import annotations

from collections.abc import Callable, Sequence
from dataclasses import dataclass

import numpy as np

from core import metrics, model, synthesis
from core.preset import Preset
from core.recording import Recording, Segment

#: dominances below this fraction of full are not drawn
DOMINANCE_SHOWN = 1e-2


@dataclass
class ChannelCurves:
    """Everything one channel plot of one recording shows (times already offset)."""

    times: np.ndarray  # (N,) s
    observed: np.ndarray | None  # (N,) mm, NaN where missing
    model: np.ndarray  # (N,) mm, F + rest
    dom_x: np.ndarray  # NaN-separated x of every segment's T*D + rest
    dom_y: np.ndarray
    rd_y: np.ndarray  # the same with R*D instead of D
    sel_x: np.ndarray  # the selected phoneme's scaled dominances only
    sel_y: np.ndarray
    t_i: np.ndarray  # (n,) target times
    targets: np.ndarray  # (n,) T + rest
    phonemes: list[str]  # (n,) model phoneme of every segment
    rest: float


def rest_value(recording: Recording, channel: str) -> float:
    value = recording.rest.get(channel, 0.0)
    return float(value) if value is not None and np.isfinite(value) else 0.0


def segments_of(recording: Recording) -> list[Segment]:
    return list(recording.phones)


def segment_arrays(recording: Recording) -> tuple[np.ndarray, np.ndarray, list[str]]:
    """Starts (s), ends (s) and labels of the recording's phones."""
    segs = segments_of(recording)
    return (np.asarray([s.start for s in segs], dtype=float),
            np.asarray([s.end for s in segs], dtype=float), [s.label for s in segs])


def visible_slice(starts: np.ndarray, ends: np.ndarray, x0: float, x1: float,
                  ) -> tuple[int, int]:
    """``(i0, i1)``: the segments ``i0 <= i < i1`` that overlap ``x0..x1`` (segments sorted
    by time, not overlapping)."""
    i0 = int(np.searchsorted(ends, x0, side="right"))
    i1 = int(np.searchsorted(starts, x1, side="left"))
    return i0, max(i0, i1)


def channel_curves(
    preset: Preset, recording: Recording, channel: str, *, selected: str | None = None,
    offset: float = 0.0, preset_only: bool = False, with_rd: bool = True,
) -> ChannelCurves:
    """The curves of ``channel`` of ``recording`` under ``preset``.

    ``offset`` (s) shifts every time (overlay alignment). ``preset_only`` skips the dominance
    packing (the proposal curve and overlays need the model curve alone).
    """
    return channels_curves(preset, recording, [channel], selected=selected, offset=offset,
                           preset_only=preset_only, with_rd=with_rd)[channel]


def channels_curves(
    preset: Preset, recording: Recording, channels: Sequence[str], *,
    selected: str | None = None, offset: float = 0.0, preset_only: bool = False,
    with_rd: bool = True, cache: dict | None = None,
) -> dict[str, ChannelCurves]:
    """:func:`channel_curves` of several channels, computed together: the labels looked up
    once, the model evaluated once for all of them (a label edit redraws every channel).

    ``cache``: a dict kept by the caller between calls (the previews of a boundary drag):
    the segments whose inputs did not change keep their curves from the last call
    (``previous`` of :func:`core.model.components`), and the same labels, channels and
    speech rate under the same preset take the last call's parameters: the caller drops
    them (``cache.pop("params")``) whenever the preset's values may have changed."""
    times = np.asarray(recording.times, dtype=float)
    segs = segments_of(recording)
    shifted = times + offset
    empty = np.zeros(0)
    rests = {ch: rest_value(recording, ch) for ch in channels}

    def observed(ch: str) -> np.ndarray | None:
        obs = recording.channels.get(ch)
        return None if obs is None else np.asarray(obs, dtype=float)

    if not segs or not channels:
        return {ch: ChannelCurves(shifted, observed(ch), np.full_like(times, rests[ch]),
                                  empty, empty, empty, empty, empty, empty, empty, [],
                                  rests[ch]) for ch in channels}
    labels = [s.label for s in segs]
    start = np.asarray([s.start for s in segs], dtype=float)
    end = np.asarray([s.end for s in segs], dtype=float)
    rate = metrics.recording_rate(recording, preset)
    known = (id(preset), labels, list(channels), rate)
    if cache is not None and cache.get("params", (None,))[0] == known:
        p, phon = cache["params"][1:]
    else:
        p = preset.channels_segment_params(labels, list(channels), rate)
        phon = preset.names_of(labels)
        if cache is not None:
            cache["params"] = (known, p, phon)
    if preset_only:
        f = model.evaluate(times, start, end, p, preset.variant)
        return {ch: ChannelCurves(shifted, observed(ch), f[k] + rests[ch], empty, empty, empty,
                                  empty, empty, empty, empty, phon, rests[ch])
                for k, ch in enumerate(channels)}
    key = (tuple(channels), preset.variant)
    previous = cache.pop(key, None) if cache is not None else None
    if cache is not None:  # the previous result is written over (overwrite=True)
        for k in [k for k in cache if k != "params"]:
            del cache[k]
    comp = model.components(times, start, end, p, preset.variant, previous,
                            overwrite=cache is not None)
    if cache is not None:
        cache[key] = comp
    mask = np.asarray([ph == selected for ph in phon], dtype=bool)
    T = np.asarray(p["T"], dtype=float)  # (channels, n)
    rest = np.asarray([rests[ch] for ch in channels], dtype=float)
    D = comp["D"]  # (channels, n, N)
    C, n, N = D.shape
    # every segment's curve and a NaN after it, flattened: (channels, n * (N + 1))
    xs = np.concatenate([np.broadcast_to(shifted, (n, N)), np.full((n, 1), np.nan)],
                        axis=1).ravel()

    def rows(a: np.ndarray) -> np.ndarray:
        out = np.empty((C, n, N + 1))
        out[:, :, :N] = a
        out[:, :, N] = np.nan
        return out.reshape(C, -1)

    dom = rows(T[:, :, None] * D + rest[:, None, None])
    rd = rows(T[:, :, None] * comp["RD"] + rest[:, None, None]) if with_rd else None
    # only where a dominance matters (> 1 % of full) and moves the curve (T != 0): a flat
    # line on the rest value says nothing, and fewer points draw faster
    show = np.zeros((C, n, N + 1), dtype=bool)
    np.greater(D, DOMINANCE_SHOWN, out=show[:, :, :N])
    show[:, :, :N] &= (T != 0.0)[:, :, None]
    show = show.reshape(C, -1)
    sel_show = show & np.repeat(mask, N + 1)[None, :]
    dom_xs, sel_xs = _pack(xs, show), _pack(xs, sel_show)
    out = {}
    for k, ch in enumerate(channels):
        keep, x = dom_xs[k]
        sel_keep, sel_x = sel_xs[k]
        out[ch] = ChannelCurves(
            times=shifted, observed=observed(ch), model=comp["F"][k] + rest[k],
            dom_x=x, dom_y=_packed(dom[k], show[k], keep), sel_x=sel_x,
            sel_y=_packed(dom[k], sel_show[k], sel_keep),
            rd_y=_packed(rd[k], show[k], keep) if with_rd else empty,
            t_i=comp["t_i"][k] + offset, targets=T[k] + rest[k], phonemes=phon,
            rest=float(rest[k]),
        )
    return out


def _pack(x: np.ndarray, show: np.ndarray) -> list[tuple[np.ndarray, np.ndarray]]:
    """Per row of ``show`` (channels, L) over the flattened curves ``x`` (L,): which points
    are kept (the shown points, and one NaN right after each run of them), and ``x`` there
    (NaN at the gaps)."""
    prev = np.zeros_like(show)
    prev[:, 1:] = show[:, :-1]
    keep = show | prev  # a shown point, or the NaN gap right after a run
    xs = np.where(show, x[None, :], np.nan)
    return [(keep[k], xs[k][keep[k]]) for k in range(show.shape[0])]


def _packed(y: np.ndarray, show: np.ndarray, keep: np.ndarray) -> np.ndarray:
    """``y`` at the points :func:`_pack` kept, NaN at its gaps."""
    return np.where(show, y, np.nan)[keep]


def align_offset(reference: Recording, other: Recording, phone_index: int | None,
                 label_map: Callable[[str], str] | None = None) -> float:
    """Time shift (s) that puts ``other``'s phone ``phone_index`` at ``reference``'s.

    Phones are compared as model phonemes when a ``label_map`` is given (so HPRC's ``S`` and
    MOCHA's ``s`` match), else by their raw labels. The phone is matched by position when both
    sequences agree there, else by the first phone of ``other`` with the same phoneme; no
    match (or no index) gives 0.
    """
    if phone_index is None:
        return 0.0
    ref = segments_of(reference)
    oth = segments_of(other)
    if not 0 <= phone_index < len(ref):
        return 0.0
    key = label_map if label_map is not None else (lambda label: label)
    want = key(ref[phone_index].label)
    if phone_index < len(oth) and key(oth[phone_index].label) == want:
        match = oth[phone_index]
    else:
        match = next((s for s in oth if key(s.label) == want), None)
    if match is None:
        return 0.0
    return float(ref[phone_index].start - match.start)


def channels_of(recordings: Sequence[Recording], order: Sequence[str]) -> list[str]:
    """Channels any of ``recordings`` has, in ``order`` first, then the rest sorted."""
    names: set[str] = set()
    for rec in recordings:
        names.update(k for k, v in rec.channels.items() if v is not None)
    known = [c for c in order if c in names]
    return known + sorted(names - set(known))


def model_at(preset: Preset, recording: Recording, t: float,
             channels: Sequence[str]) -> dict[str, float]:
    """The model's displacement from rest (mm, F as the plots draw it) of each channel at
    the instant ``t``."""
    segs = segments_of(recording)
    rate = metrics.recording_rate(recording, preset)
    at = np.asarray([float(t)])
    return {ch: float(synthesis.trajectory(preset, segs, at, ch, rate, speaker=False)[0])
            for ch in channels}


def data_at(recording: Recording, t: float) -> dict[str, float]:
    """The recorded displacement from rest (mm) of each channel at the frame nearest ``t``;
    a channel missing there (NaN) is left out."""
    n = recording.n_frames
    if n == 0:
        return {}
    i = min(max(int(round((float(t) - recording.t0) * recording.rate)), 0), n - 1)
    out = {}
    for ch, values in recording.channels.items():
        v = float(values[i])
        if np.isfinite(v):
            out[ch] = v - rest_value(recording, ch)
    return out
