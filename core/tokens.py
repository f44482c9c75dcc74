"""Tokens of a phoneme or a phone sequence across a session's recordings, side by side.

A query is one symbol (``B``) or a sequence (``AA B AA``): consecutive phones whose labels the
preset reads as those symbols (:meth:`core.preset.Preset.name_of`, the lookup every front end
uses, so ``b``, ``B`` and the preset's own key all match ``B``). A :class:`Token` is one match:
its recording, its phones and its central phone (the middle one of the sequence; of an even
sequence, the one before the middle).

A :class:`TokenSet` puts the tokens on one time axis relative to an alignment point per token
(the central phone's start or centre, or a landmark of its gesture, see
:data:`LANDMARKS`), from ``before`` s before it to ``after`` s after it, at one ``step``. Per
channel it gives every token's data resampled on that axis and its model evaluated at the
axis's times (NaN outside the recording and where it has no sample), and the ensemble mean
and sd of each, with the number of tokens that count at every time (:class:`Band`). The data
are resampled once; the model is evaluated once per recording (not per token) when the preset
changes, and a drag of one target needs no evaluation at all
(:meth:`TokenSet.target_response`: the model is linear in a target).
"""

from __future__ import annotations

import difflib
import math
from collections.abc import Callable, Sequence
from dataclasses import dataclass, field

import numpy as np

from .errors import UserError
from .kinematics import find_gesture, velocity
from .labels import REST
from .metrics import predicted_channel
from .preset import Preset
from .recording import Recording, Segment

#: alignment points every token has: its central phone's start and centre
PHONE_ALIGNMENTS = ("start", "centre")
#: alignment points found in the data of each channel (:func:`core.kinematics.find_gesture`)
LANDMARKS = ("onset", "peak_velocity", "max_constriction", "release", "offset")
ALIGNMENTS = PHONE_ALIGNMENTS + LANDMARKS

DEFAULT_BEFORE = 0.15
DEFAULT_AFTER = 0.15


@dataclass(frozen=True)
class Token:
    """One occurrence of a query: ``phones`` are the matched phones of recording ``index``
    (its id ``recording``), starting at phone ``first`` of that recording; ``centre`` indexes
    the central phone in ``phones``."""

    recording: str
    index: int
    first: int
    phones: tuple[Segment, ...]
    centre: int

    @property
    def central(self) -> Segment:
        return self.phones[self.centre]

    @property
    def start(self) -> float:
        """Start of the whole matched sequence (s)."""
        return self.phones[0].start

    @property
    def end(self) -> float:
        """End of the whole matched sequence (s)."""
        return self.phones[-1].end

    @property
    def duration(self) -> float:
        """Duration of the central phone (s)."""
        return self.central.duration

    def phone_time(self, align: str) -> float:
        """The central phone's ``start`` or ``centre`` (s)."""
        if align == "start":
            return self.central.start
        if align == "centre":
            return self.central.mid
        raise ValueError(f"{align!r} is not a phone alignment ({', '.join(PHONE_ALIGNMENTS)})")


def query_symbols(query: str | Sequence[str]) -> tuple[str, ...]:
    """The symbols of a query typed as ``"AA B AA"`` (or given as a list)."""
    parts = query.split() if isinstance(query, str) else [str(q).strip() for q in query]
    return tuple(p for p in parts if p)


def session_phonemes(preset: Preset, recordings: Sequence[Recording]) -> list[str]:
    """The names (:meth:`Preset.name_of`) of the phones in ``recordings``, most frequent
    first (then alphabetically), rest left out: what a query can ask for."""
    counts: dict[str, int] = {}
    for rec in recordings:
        for name in preset.names_of(s.label for s in rec.phones):
            if name != REST:
                counts[name] = counts.get(name, 0) + 1
    return sorted(counts, key=lambda n: (-counts[n], n))


def check_query(preset: Preset, recordings: Sequence[Recording],
                query: str | Sequence[str]) -> tuple[str, ...]:
    """The query's symbols read as preset names; UserError for an empty query or a symbol no
    phone of the recordings reads as, naming it and suggesting the session's phonemes."""
    symbols = query_symbols(query)
    if not symbols:
        raise UserError("no phoneme given: type one (B) or a sequence (AA B AA)")
    names = tuple(preset.name_of(s) for s in symbols)
    known = set(session_phonemes(preset, recordings)) | {REST}
    for sym, name in zip(symbols, names, strict=True):
        if name not in known:
            have = session_phonemes(preset, recordings)
            close = difflib.get_close_matches(name, have, n=3, cutoff=0.3)
            hint = f"did you mean {', '.join(close)}? " if close else ""
            listed = ", ".join(have) if have else "none: the recordings have no phone labels"
            raise UserError(f"no phone of the session's recordings is {sym!r}; {hint}"
                            f"the session's phonemes are {listed}")
    return names


def find_tokens(preset: Preset, recordings: Sequence[tuple[str, Recording]],
                query: str | Sequence[str]) -> list[Token]:
    """Every token of ``query`` in ``recordings`` (``(id, recording)`` pairs), in recording
    order then time order; overlapping matches all count (``AA AA`` in three AAs gives two)."""
    names = tuple(preset.name_of(s) for s in query_symbols(query))
    if not names:
        return []
    n, centre = len(names), (len(names) - 1) // 2
    out: list[Token] = []
    for index, (rid, rec) in enumerate(recordings):
        read = preset.names_of(s.label for s in rec.phones)
        for i in range(len(read) - n + 1):
            if tuple(read[i:i + n]) == names:
                out.append(Token(rid, index, i, tuple(rec.phones[i:i + n]), centre))
    return out


def gesture_span(token: Token, recording: Recording) -> tuple[float, float]:
    """Where a token's gesture is looked for: from the start of the phone before its central
    phone to the end of the phone after it (the central phone's own edge where there is
    none), so that the closing movement before the phone and the release after it count and
    the phone lies in the span's middle, where the maximum constriction is looked for."""
    k = token.first + token.centre
    phones = recording.phones
    lo = phones[k - 1].start if k > 0 else phones[k].start
    hi = phones[k + 1].end if k + 1 < len(phones) else phones[k].end
    return lo, hi


@dataclass(frozen=True)
class Band:
    """The ensemble of curves at every time: NaN-aware mean, sample sd (NaN below two
    tokens) and the number of tokens with a value."""

    mean: np.ndarray
    sd: np.ndarray
    count: np.ndarray


def band(curves: np.ndarray) -> Band:
    """The :class:`Band` of ``curves`` (tokens x times), each time over its finite values."""
    c = np.atleast_2d(np.asarray(curves, dtype=float))
    ok = np.isfinite(c)
    count = ok.sum(axis=0)
    total = np.where(ok, c, 0.0).sum(axis=0)
    with np.errstate(invalid="ignore", divide="ignore"):
        mean = np.where(count > 0, total / np.maximum(count, 1), np.nan)
        dev = np.where(ok, c - mean, 0.0)
        var = (dev * dev).sum(axis=0) / np.maximum(count - 1, 1)
    sd = np.where(count > 1, np.sqrt(var), np.nan)
    return Band(mean, sd, count)


@dataclass(frozen=True)
class ChannelCurves:
    """One channel of a token set: the relative time axis (s, 0 = the alignment point), each
    token's data and model (tokens x times, mm) and their bands."""

    times: np.ndarray
    data: np.ndarray
    model: np.ndarray
    data_band: Band
    model_band: Band


def resample(times: np.ndarray, values: np.ndarray, at: np.ndarray) -> np.ndarray:
    """``values`` (on ``times``) linearly interpolated at ``at``; NaN outside the recording
    and wherever a neighbouring sample is missing."""
    if times.size == 0:
        return np.full(np.shape(at), np.nan)
    return np.interp(at, times, values, left=np.nan, right=np.nan)


@dataclass
class TokenSet:
    """Tokens on one relative time axis (see the module docstring). ``recordings``: every
    recording a token's ``index`` points to. ``step`` (s): the axis's spacing, by default the
    shortest frame period of the tokens' recordings. ``share``: the share of peak velocity
    that finds the landmarks (:func:`core.kinematics.find_gesture`). ``from_rest``: curves
    as displacements from each recording's rest value (tokens of several speakers then
    share one target), else in mm as recorded."""

    tokens: list[Token]
    recordings: Sequence[Recording]
    align: str = "centre"
    before: float = DEFAULT_BEFORE
    after: float = DEFAULT_AFTER
    step: float | None = None
    share: float = 0.2
    from_rest: bool = False
    #: the relative time axis (s, 0 = the alignment point)
    times: np.ndarray = field(init=False, repr=False)
    _data: dict[str, np.ndarray] = field(default_factory=dict, init=False, repr=False)
    _anchors: dict[str, np.ndarray] = field(default_factory=dict, init=False, repr=False)
    _data_band: dict[str, Band] = field(default_factory=dict, init=False, repr=False)

    def __post_init__(self) -> None:
        if self.align not in ALIGNMENTS:
            raise UserError(f"unknown alignment {self.align!r}; choose one of "
                            f"{', '.join(ALIGNMENTS)}")
        for name, v in (("before", self.before), ("after", self.after)):
            if not (math.isfinite(v) and 0 <= v <= 10):
                raise UserError(f"the window's {name} must be between 0 and 10 s, not {v:g}")
        if self.step is None:
            rates = [self.recordings[t.index].rate for t in self.tokens] or [100.0]
            self.step = 1.0 / max(rates)
        if not (math.isfinite(self.step) and self.step > 0):
            raise UserError(f"the time step must be a positive number of s, not {self.step}")
        n_before = int(round(self.before / self.step))
        n_after = int(round(self.after / self.step))
        self.times = np.arange(-n_before, n_after + 1) * self.step

    def __len__(self) -> int:
        return len(self.tokens)

    def anchors(self, channel: str) -> np.ndarray:
        """Each token's alignment time (s, on its recording's time axis); NaN where the
        landmark it is aligned at was not found in the data."""
        key = channel if self.align in LANDMARKS else ""
        got = self._anchors.get(key)
        if got is None:
            if self.align in PHONE_ALIGNMENTS:
                got = np.array([t.phone_time(self.align) for t in self.tokens], dtype=float)
            else:
                got = self._landmark_anchors(channel)
            self._anchors[key] = got
        return got

    def _landmark_anchors(self, channel: str) -> np.ndarray:
        out = np.full(len(self.tokens), np.nan)
        speeds: dict[int, np.ndarray] = {}
        for i, tok in enumerate(self.tokens):
            rec = self.recordings[tok.index]
            x = rec.channels.get(channel)
            if x is None:
                continue
            if tok.index not in speeds:
                speeds[tok.index] = velocity(rec.times, x)
            g = find_gesture(rec.times, x, speeds[tok.index], gesture_span(tok, rec),
                             self.share)
            t = getattr(g, self.align)
            out[i] = np.nan if t is None else t
        return out

    def _grid(self, channel: str,
              curve_of: Callable[[int, np.ndarray], np.ndarray | None]) -> np.ndarray:
        """Tokens x times of ``curve_of(recording index, times)`` at each token's times on
        the relative axis (None: no such channel), NaN outside its recording, minus the
        recording's rest with :attr:`from_rest`."""
        anchors = self.anchors(channel)
        out = np.full((len(self.tokens), self.times.size), np.nan)
        rows: dict[int, list[int]] = {}
        for i, tok in enumerate(self.tokens):
            if math.isfinite(anchors[i]):
                rows.setdefault(tok.index, []).append(i)
        for k, idx in rows.items():
            rec = self.recordings[k]
            at = anchors[idx][:, None] + self.times[None, :]
            y = curve_of(k, at.ravel())
            if y is None:
                continue
            y = y.reshape(at.shape)
            last = rec.times[-1] if rec.n_frames else rec.t0
            y[(at < rec.t0 - 1e-9) | (at > last + 1e-9)] = np.nan
            out[idx] = y - rec.rest.get(channel, 0.0) if self.from_rest else y
        return out

    def data(self, channel: str) -> np.ndarray:
        """Every token's recorded ``channel`` on the relative axis, linearly interpolated
        between frames (computed once)."""
        got = self._data.get(channel)
        if got is None:
            def curve(k: int, at: np.ndarray) -> np.ndarray | None:
                rec = self.recordings[k]
                x = rec.channels.get(channel)
                return None if x is None else resample(rec.times, x, at)
            got = self._data[channel] = self._grid(channel, curve)
        return got

    def model(self, preset: Preset, channel: str) -> np.ndarray:
        """Every token's model curve (rest + F, as drawn against the data) evaluated at the
        relative axis's times, at the same alignment as the data: one model evaluation per
        recording, at those times only."""
        def curve(k: int, at: np.ndarray) -> np.ndarray | None:
            rec = self.recordings[k]
            if channel not in rec.channels:
                return None
            return predicted_channel(preset, rec, channel, at)
        return self._grid(channel, curve)

    def curves(self, preset: Preset, channel: str) -> ChannelCurves:
        """Data, model and both bands of one channel."""
        return self.with_model(channel, self.model(preset, channel))

    def with_model(self, channel: str, model: np.ndarray) -> ChannelCurves:
        """The curves of one channel with ``model`` (tokens x times) as the model."""
        data = self.data(channel)
        got = self._data_band.get(channel)
        if got is None:
            got = self._data_band[channel] = band(data)
        return ChannelCurves(self.times, data, model, got, band(model))

    def target_response(self, preset: Preset, phoneme: str, channel: str
                        ) -> tuple[np.ndarray, np.ndarray]:
        """``(model, change)`` of ``channel``: the model now, and its change per mm added to
        the target T of ``phoneme``. The model is linear in each target (eq. 6: F = sum T S R
        D / sum R D, whose weights do not depend on T; the speaker profile is affine), so
        with T moved by ``d`` it is ``model + d * change``: a drag of the target redraws
        from it without evaluating the model again."""
        T0 = preset.params(phoneme, channel)["T"]
        at, up = preset.copy(), preset.copy()
        at.set(phoneme, channel, "T", T0)  # its own entry, as the drag will give it
        step = 1.0
        try:
            up.set(phoneme, channel, "T", T0 + step)
        except ValueError:  # at the largest target accepted: the other way
            step = -1.0
            up.set(phoneme, channel, "T", T0 + step)
        base = self.model(at, channel)
        return base, (self.model(up, channel) - base) / step
