"""Acoustic context for the plots: a waveform envelope and a wide-band spectrogram of a time
span, at a given number of columns (the screen's pixels), with numpy and scipy only.

Both are computed for the visible span alone, so their cost depends on the screen width and
not on the recording's length: a 30 s recording zooms as fast as a 2 s one.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
from scipy import signal

#: wide-band analysis window (s): resolves glottal pulses and formant transitions
WINDOW_S = 0.005
#: highest frequency shown (Hz)
MAX_FREQ = 8000.0
#: dynamic range (dB) below the span's loudest cell that is drawn (darker = louder)
DYNAMIC_RANGE_DB = 50.0
#: pre-emphasis from this frequency (Hz), +6 dB/octave, as phonetic software does
PRE_EMPHASIS_HZ = 50.0


@dataclass(frozen=True)
class Spectrogram:
    """Power in dB, one row per time column: ``db[i, j]`` at ``times[i]``, ``freqs[j]``;
    ``level`` is 0 dB at the loudest cell and ``-DYNAMIC_RANGE_DB`` at the floor."""

    times: np.ndarray  # (nt,) s, column centres
    freqs: np.ndarray  # (nf,) Hz
    db: np.ndarray  # (nt, nf)
    t0: float  # left edge of the first column (s)
    t1: float  # right edge of the last column (s)
    f_max: float  # top edge of the last row (Hz)


def _span(n: int, rate: float, t0: float, start: float, end: float) -> tuple[int, int]:
    i0 = int(np.floor((start - t0) * rate))
    i1 = int(np.ceil((end - t0) * rate))
    return max(0, i0), min(n, max(i1, 0))


def spectrogram(audio: np.ndarray, rate: float, start: float, end: float, columns: int, *,
                t0: float = 0.0, window_s: float = WINDOW_S, max_freq: float = MAX_FREQ,
                dynamic_range: float = DYNAMIC_RANGE_DB) -> Spectrogram | None:
    """The spectrogram of ``audio`` (starting at time ``t0``) between ``start`` and ``end``
    with at most ``columns`` time columns; None when the span holds no audio."""
    x = np.asarray(audio, dtype=float)
    i0, i1 = _span(len(x), rate, t0, start, end)
    if i1 - i0 < 2 or columns < 1:
        return None
    nwin = max(8, int(round(window_s * rate)))
    hop = (i1 - i0) / columns if i1 - i0 > columns else 1.0
    n_cols = max(1, int(round((i1 - i0) / hop)))
    centres = i0 + (np.arange(n_cols) + 0.5) * hop  # in samples
    # one frame of nwin + 1 samples around each column centre (zeros outside the audio)
    starts = np.round(centres).astype(int) - nwin // 2 - 1
    a, b = max(0, int(starts[0])), min(len(x), int(starts[-1]) + nwin + 1)
    pad = nwin + 1
    padded = np.concatenate([np.zeros(pad), x[a:b], np.zeros(pad)])
    frames = padded[(starts - a + pad)[:, None] + np.arange(nwin + 1)[None, :]]
    # +6 dB/octave above PRE_EMPHASIS_HZ: the higher formants show as well as the first
    alpha = float(np.exp(-2 * np.pi * PRE_EMPHASIS_HZ / rate))
    frames = frames[:, 1:] - alpha * frames[:, :-1]
    win = signal.windows.gaussian(nwin, std=nwin / 6, sym=True)
    mfft = max(512, 1 << int(np.ceil(np.log2(nwin))))
    spec = np.fft.rfft((frames - frames.mean(axis=1, keepdims=True)) * win, n=mfft, axis=1)
    freqs = np.fft.rfftfreq(mfft, 1.0 / rate)
    keep = freqs <= min(max_freq, rate / 2)
    power = np.abs(spec[:, keep]) ** 2
    db = 10 * np.log10(np.maximum(power, 1e-30))
    db = np.clip(db - db.max(), -dynamic_range, 0.0)
    fk = freqs[keep]
    df = fk[1] - fk[0] if len(fk) > 1 else rate / mfft
    times = t0 + centres / rate
    return Spectrogram(times=times, freqs=fk, db=db, t0=float(t0 + i0 / rate),
                       t1=float(t0 + (i0 + n_cols * hop) / rate), f_max=float(fk[-1] + df / 2))


def waveform(audio: np.ndarray, rate: float, start: float, end: float, columns: int, *,
             t0: float = 0.0) -> tuple[np.ndarray, np.ndarray]:
    """(times, values) to draw ``audio`` between ``start`` and ``end`` on ``columns`` pixels:
    the samples themselves when there are few, else each column's minimum and maximum (so no
    peak is lost), as consecutive points."""
    x = np.asarray(audio)
    i0, i1 = _span(len(x), rate, t0, start, end)
    if i1 - i0 < 1:
        return np.zeros(0), np.zeros(0)
    if i1 - i0 <= 2 * max(columns, 1):
        idx = np.arange(i0, i1)
        return t0 + idx / rate, x[i0:i1].astype(float)
    per = int(np.ceil((i1 - i0) / columns))
    n = (i1 - i0) // per
    block = x[i0:i0 + n * per].reshape(n, per)
    lo, hi = block.min(axis=1), block.max(axis=1)
    centres = t0 + (i0 + (np.arange(n) + 0.5) * per) / rate
    ts = np.repeat(centres, 2)
    vs = np.empty(2 * n)
    vs[0::2], vs[1::2] = lo, hi
    return ts, vs
