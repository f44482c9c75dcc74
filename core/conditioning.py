"""Signal conditioning of recorded channels: the finite runs a series is made of.

A recorded series has gaps (NaN: a dropout, a break, padding). Everything that works on
neighbouring samples (a derivative, a filter) works on each finite run on its own, so that a
gap stays a gap and nothing is made up across it.

A session may set a zero-phase low-pass (:class:`LowPass`, a Butterworth run forwards and
backwards with :func:`scipy.signal.sosfiltfilt`): the fit and the evaluation then compare the
model with the filtered data (:func:`filtered_recording`), and every report says which
(:func:`data_text`).
"""

from __future__ import annotations

import dataclasses
import math
from collections.abc import Mapping
from dataclasses import dataclass
from typing import Any

import numpy as np


def finite_runs(x: np.ndarray) -> list[tuple[int, int]]:
    """The ``(start, stop)`` index ranges of the runs of finite samples of a 1-D series, in
    order (``x[start:stop]`` is finite, its neighbours are not)."""
    ok = np.isfinite(np.asarray(x, dtype=float))
    if not ok.any():
        return []
    edges = np.diff(np.concatenate([[0], ok.view(np.int8), [0]]))
    starts = np.flatnonzero(edges == 1)
    stops = np.flatnonzero(edges == -1)
    return [(int(a), int(b)) for a, b in zip(starts, stops, strict=True)]


#: the highest Butterworth order a low-pass may have (applied twice, forwards and backwards)
MAX_ORDER = 8


@dataclass(frozen=True)
class LowPass:
    """A zero-phase Butterworth low-pass: ``cutoff_hz`` (the -3 dB point of each pass; run
    forwards and backwards, the response is squared) and ``order`` (1 to :data:`MAX_ORDER`).
    """

    cutoff_hz: float
    order: int = 4

    def __post_init__(self) -> None:
        c, o = self.cutoff_hz, self.order
        if isinstance(c, bool) or not isinstance(c, (int, float, np.floating, np.integer)) \
                or not math.isfinite(c) or c <= 0:
            raise ValueError(f"the low-pass cutoff must be a positive number of Hz, not {c!r}")
        if isinstance(o, bool) or not isinstance(o, (int, np.integer)) \
                or not 1 <= o <= MAX_ORDER:
            raise ValueError(f"the low-pass order must be a whole number from 1 to "
                             f"{MAX_ORDER}, not {o!r}")
        object.__setattr__(self, "cutoff_hz", float(c))
        object.__setattr__(self, "order", int(o))

    def check(self, rate: float, where: str = "") -> None:
        """ValueError unless the cutoff is below the Nyquist frequency of ``rate`` Hz
        (``where`` names the recording in the message)."""
        nyquist = 0.5 * float(rate)
        if self.cutoff_hz >= nyquist:
            of = f" of {where}" if where else ""
            raise ValueError(f"low-pass cutoff {self.cutoff_hz:g} Hz is not below the Nyquist "
                             f"frequency{of} ({nyquist:g} Hz at {float(rate):g} Hz sampling)")

    def describe(self) -> str:
        """``"filtered 12 Hz, order 4"``: what the reports say of the data."""
        return f"filtered {self.cutoff_hz:g} Hz, order {self.order}"

    def to_json(self) -> dict[str, Any]:
        return {"cutoff_hz": self.cutoff_hz, "order": self.order}

    @classmethod
    def from_json(cls, data: Any, where: str = "lowpass") -> LowPass | None:
        """A filter from its JSON object (None for null); ValueError names the field."""
        if data is None:
            return None
        if not isinstance(data, Mapping):
            raise ValueError(f"{where} must be an object {{\"cutoff_hz\", \"order\"}}")
        unknown = sorted(set(data) - {"cutoff_hz", "order"})
        if unknown:
            raise ValueError(f"{where}.{unknown[0]} is not a filter field (cutoff_hz, order)")
        if "cutoff_hz" not in data:
            raise ValueError(f"{where}.cutoff_hz is missing")
        try:
            return cls(data["cutoff_hz"], data.get("order", 4))
        except ValueError as exc:
            raise ValueError(f"{where}: {exc}") from None


def data_text(lowpass: LowPass | None) -> str:
    """What the data compared is: ``"filtered 12 Hz, order 4"`` or ``"raw"``."""
    return "raw" if lowpass is None else lowpass.describe()


def lowpass_series(x: np.ndarray, rate: float, lowpass: LowPass) -> tuple[np.ndarray, int]:
    """``x`` filtered with ``lowpass`` (:func:`scipy.signal.sosfiltfilt` of a Butterworth
    in second-order sections) over each finite run on its own: gaps stay gaps. Returns the
    filtered series and the number of runs too short for the filter, left as they were."""
    from scipy import signal

    lowpass.check(rate)
    sos = signal.butter(lowpass.order, lowpass.cutoff_hz, btype="low", output="sos", fs=rate)
    x = np.asarray(x, dtype=float)
    out = x.copy()
    short = 0
    for a, b in finite_runs(x):
        try:
            out[a:b] = signal.sosfiltfilt(sos, x[a:b])
        except ValueError:  # a run no longer than the filter's padding
            short += 1
    return out, short


def filtered_recording(recording: Any, lowpass: LowPass | None) -> Any:
    """A copy of ``recording`` whose channels and sensors are filtered with ``lowpass``
    (None: the raw recording; a raw one is returned itself). The copy keeps the raw one as
    ``raw`` and the filter as ``lowpass``; filtering a filtered recording starts again from
    the raw. Runs too short for the filter stay raw, and the copy's warnings say how many.
    ValueError (naming the rate; the caller names the recording) when the cutoff is not
    below its Nyquist frequency."""
    raw = getattr(recording, "raw", None) or recording
    if lowpass is None:
        if raw is recording:  # raw already (or a recording-like object without a filter)
            return recording
        return dataclasses.replace(recording, channels=raw.channels, sensors=raw.sensors,
                                   load_warnings=raw.load_warnings, lowpass=None, raw=None)
    lowpass.check(raw.rate)
    short = 0
    channels = {}
    for c, x in raw.channels.items():
        channels[c], n = lowpass_series(x, raw.rate, lowpass)
        short += n
    sensors = {}
    for s, pos in raw.sensors.items():
        cols = [lowpass_series(pos[:, k], raw.rate, lowpass) for k in range(pos.shape[1])]
        sensors[s] = np.stack([c for c, _ in cols], axis=1) if cols else pos
    warnings = list(raw.load_warnings)
    if short:
        warnings.append(f"{lowpass.describe()}: {short} run(s) of samples between gaps too "
                        "short for the filter are left raw")
    return dataclasses.replace(recording, channels=channels, sensors=sensors,
                               load_warnings=warnings, lowpass=lowpass, raw=raw)


def conditioned(recording: Any, lowpass: LowPass | None) -> tuple[Any, str]:
    """:func:`filtered_recording`, or, where the filter cannot apply (a cutoff not below
    the recording's Nyquist frequency), the raw recording with the reason among its
    warnings; and that reason ("" when filtered as asked)."""
    try:
        return filtered_recording(recording, lowpass), ""
    except ValueError as exc:
        why = f"{exc}; its data stay raw"
        raw = filtered_recording(recording, None)
        if why in raw.load_warnings:
            return raw, why
        return dataclasses.replace(raw, load_warnings=[*raw.load_warnings, why]), why
