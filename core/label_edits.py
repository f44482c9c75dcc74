"""Edits of a recording's label tiers: move, insert and delete a boundary, rename a segment,
split a word into phones.

The tiers are plain data (:class:`Tiers`: the phones, the words and the signal's span) and
every edit returns new tiers, leaving the old ones as they were (an undo keeps them). A
boundary is named by its tier and its time. The tiers stay consistent: a word boundary is a
phone boundary, so a boundary both tiers share moves in both, a boundary inserted on the word
tier splits the phone under it too, and a phone boundary that is also a word boundary is not
deleted from the phone tier alone. Every time stays inside the signal and no segment becomes
shorter than :data:`MIN_SEGMENT_S`. An edit that cannot be done raises
:class:`LabelEditError`, saying why, and changes nothing.
"""

from __future__ import annotations

import dataclasses
from collections.abc import Iterable, Mapping, Sequence
from dataclasses import dataclass
from typing import Any

import numpy as np

from .bounds import finite_number
from .errors import UserError
from .kinematics import velocity
from .recording import Recording, Segment

PHONES, WORDS = "phones", "words"
TIERS = (PHONES, WORDS)
#: the shortest a segment may become by an edit (s)
MIN_SEGMENT_S = 0.001
#: two times closer than this are the same boundary (s)
SAME_S = 1e-6


class LabelEditError(UserError):
    """An edit of the labels that cannot be done; the message says why."""


def _q(label: str) -> str:
    """A label in a message, in quotes that a label's own apostrophes do not end."""
    return f"\u201c{label}\u201d"


def _singular(tier: str) -> str:
    return "phone" if tier == PHONES else "word"


def check_label(label: str, what: str = "label") -> str:
    """``label`` without surrounding spaces; LabelEditError when nothing is left."""
    text = str(label).strip()
    if not text:
        raise LabelEditError(f"an empty {what} is not allowed: type a label (a pause is "
                             "'sil' or '#')")
    if any(c in text for c in "\n\r\t"):
        raise LabelEditError(f"the {what} {_q(text)} holds a line break or a tab")
    return text


def _copy(segs: Iterable[Segment]) -> tuple[Segment, ...]:
    return tuple(Segment(s.label, float(s.start), float(s.end)) for s in segs)


@dataclass(frozen=True)
class Tiers:
    """A recording's phones and words (each in time order, not overlapping) and the span of
    its signal ``[start, end]`` (s), which every time stays inside."""

    phones: tuple[Segment, ...]
    words: tuple[Segment, ...]
    start: float
    end: float

    @classmethod
    def of(cls, rec: Recording) -> Tiers:
        """The tiers of a recording (copies: editing them leaves the recording alone)."""
        return cls(_copy(rec.phones), _copy(rec.words), float(rec.t0), float(rec.end))

    def tier(self, name: str) -> tuple[Segment, ...]:
        if name not in TIERS:
            raise ValueError(f"unknown tier {_q(name)} (tiers: {', '.join(TIERS)})")
        return self.phones if name == PHONES else self.words

    def with_tier(self, name: str, segs: Iterable[Segment]) -> Tiers:
        return dataclasses.replace(self, **{name: tuple(segs)})

    def boundaries(self, name: str) -> np.ndarray:
        """The sorted times of the tier's boundaries (every segment's start and end)."""
        segs = self.tier(name)
        if not segs:
            return np.zeros(0)
        t = np.array([x for s in segs for x in (s.start, s.end)], dtype=float)
        t = np.unique(t)
        return t[np.concatenate([[True], np.diff(t) > SAME_S])]

    def has_boundary(self, name: str, t: float) -> bool:
        b = self.boundaries(name)
        return bool(b.size) and bool(np.min(np.abs(b - t)) <= SAME_S)

    def segment_at(self, name: str, t: float) -> int | None:
        """The index of the tier's segment holding ``t`` (its start included), or None."""
        for i, s in enumerate(self.tier(name)):
            if s.start - SAME_S <= t < s.end - SAME_S:
                return i
        return None

    def to_json(self) -> dict[str, Any]:
        """``{"phones": [[label, start_s, end_s], ...], "words": [...]}`` (as a session
        stores edited labels; docs/formats.md)."""
        return {name: [[s.label, s.start, s.end] for s in self.tier(name)] for name in TIERS}

    def apply(self, rec: Recording) -> Recording:
        """A copy of ``rec`` with these tiers (its default rest values follow the phones)."""
        return dataclasses.replace(rec, phones=list(_copy(self.phones)),
                                   words=list(_copy(self.words)))


def tiers_from_json(data: Any, start: float, end: float, where: str) -> Tiers:
    """Edited labels as a session stores them (:meth:`Tiers.to_json`), checked against the
    signal ``[start, end]``; ValueError naming ``where`` and the item that is wrong."""
    if not isinstance(data, Mapping) or not set(data) <= set(TIERS):
        raise ValueError(f"{where} must be an object with 'phones' and 'words' lists")
    out: dict[str, list[Segment]] = {}
    for name in TIERS:
        items = data.get(name, [])
        if not isinstance(items, list):
            raise ValueError(f"{where}.{name} must be a list of [label, start_s, end_s]")
        segs: list[Segment] = []
        for i, item in enumerate(items):
            w = f"{where}.{name}[{i}]"
            if not isinstance(item, list) or len(item) != 3 or not isinstance(item[0], str):
                raise ValueError(f"{w} must be [label, start_s, end_s]")
            a, b = finite_number(item[1], f"{w}[1]"), finite_number(item[2], f"{w}[2]")
            if not b > a or (segs and a < segs[-1].end - SAME_S):
                raise ValueError(f"{w}: {a:g}-{b:g} s is empty, backwards or overlaps the "
                                 f"{_singular(name)} before")
            if a < start - SAME_S or b > end + SAME_S:
                raise ValueError(f"{w}: {a:g}-{b:g} s lies outside the signal "
                                 f"({start:g}-{end:g} s)")
            segs.append(Segment(item[0], a, b))
        out[name] = segs
    return Tiers(tuple(out[PHONES]), tuple(out[WORDS]), float(start), float(end))


def with_edited_labels(rec: Recording, ref: Any) -> Recording:
    """``rec`` with the labels its session reference ``ref`` holds as edited
    (``ref.edited_labels``; ``rec`` itself when there are none). UserError naming the
    recording when they do not fit its signal."""
    if ref.edited_labels is None:
        return rec
    try:
        tiers = tiers_from_json(ref.edited_labels, rec.t0, rec.end, "edited_labels")
    except ValueError as exc:
        raise UserError(f"the session's edited labels do not fit the recording ({exc})",
                        ref.path) from None
    return tiers.apply(rec)


# -- moving a boundary ----------------------------------------------------------------------
def _ends_starts(segs: Sequence[Segment], t: float) -> tuple[int | None, int | None]:
    """(the segment ending at ``t``, the segment starting at ``t``), each or None."""
    left = next((i for i, s in enumerate(segs) if abs(s.end - t) <= SAME_S), None)
    right = next((i for i, s in enumerate(segs) if abs(s.start - t) <= SAME_S), None)
    return left, right


def moved_tiers(tiers: Tiers, tier: str, t: float) -> list[str]:
    """The tiers a move of the boundary at ``t`` on ``tier`` moves: that tier, and the other
    one where it has a boundary at the same time (a word boundary is a phone boundary)."""
    if not tiers.has_boundary(tier, t):
        raise LabelEditError(f"there is no {_singular(tier)} boundary at {t:.4f} s")
    return [name for name in TIERS if name == tier or tiers.has_boundary(name, t)]


def boundary_range(tiers: Tiers, tier: str, t: float) -> tuple[tuple[float, str],
                                                                 tuple[float, str]]:
    """How far the boundary at ``t`` may move, each way: ``((lo, why), (hi, why))``, where
    ``why`` names what stops it (a neighbouring boundary, the signal's edge)."""
    lo, hi = (tiers.start, "the start of the signal"), (tiers.end, "the end of the signal")
    for name in moved_tiers(tiers, tier, t):
        segs = tiers.tier(name)
        left, right = _ends_starts(segs, t)
        if left is not None:
            s = segs[left]
            cand = (s.start + MIN_SEGMENT_S, f"the start of {_singular(name)} {_q(s.label)} "
                    f"at {s.start:.4f} s")
        else:  # a gap (or the signal's start) before it
            before = [s.end for s in segs if s.end < t - SAME_S]
            cand = (max(before), f"the {_singular(name)} before, ending at {max(before):.4f} s"
                    ) if before else lo
        lo = max(lo, cand, key=lambda x: x[0])
        if right is not None:
            s = segs[right]
            cand = (s.end - MIN_SEGMENT_S, f"the end of {_singular(name)} {_q(s.label)} "
                    f"at {s.end:.4f} s")
        else:
            after = [s.start for s in segs if s.start > t + SAME_S]
            cand = (min(after), f"the {_singular(name)} after, starting at {min(after):.4f} s"
                    ) if after else hi
        hi = min(hi, cand, key=lambda x: x[0])
    return lo, hi


def move_boundary(tiers: Tiers, tier: str, t: float, new: float, *,
                  clamp: bool = False) -> Tiers:
    """Move the boundary at ``t`` on ``tier`` to ``new`` (s), in both tiers where they share
    it. Past a neighbouring boundary (or the signal's edge) it is refused, or, with
    ``clamp``, stopped :data:`MIN_SEGMENT_S` short of it."""
    (lo, lo_why), (hi, hi_why) = boundary_range(tiers, tier, t)
    new = float(new)
    if not np.isfinite(new):
        raise LabelEditError(f"a boundary cannot move to {new} s")
    if new < lo or new > hi:
        if not clamp:
            why, limit = (lo_why, lo) if new < lo else (hi_why, hi)
            raise LabelEditError(f"the boundary at {t:.4f} s cannot move to {new:.4f} s: it "
                                 f"would pass {why} (it may go to {limit:.4f} s)")
        new = min(max(new, lo), hi)
    out = tiers
    for name in moved_tiers(tiers, tier, t):
        segs = []
        for s in out.tier(name):
            a = new if abs(s.start - t) <= SAME_S else s.start
            b = new if abs(s.end - t) <= SAME_S else s.end
            segs.append(Segment(s.label, a, b))
        out = out.with_tier(name, segs)
    return out


# -- inserting and deleting a boundary ------------------------------------------------------
def _split(segs: Sequence[Segment], i: int, t: float, right: str) -> list[Segment]:
    s = segs[i]
    return [*segs[:i], Segment(s.label, s.start, t), Segment(right, t, s.end), *segs[i + 1:]]


def insert_boundary(tiers: Tiers, tier: str, t: float, label: str | None = None) -> Tiers:
    """Split the segment of ``tier`` under ``t`` at ``t``: the left part keeps its label,
    the right part is ``label`` (default: the same label). A word boundary splits the phone
    under it too (both parts keep the phone's label) unless a phone boundary is there."""
    t = float(t)
    segs = tiers.tier(tier)
    if tiers.has_boundary(tier, t):
        raise LabelEditError(f"there is a {_singular(tier)} boundary at {t:.4f} s already")
    i = tiers.segment_at(tier, t)
    if i is None:
        raise LabelEditError(f"no {_singular(tier)} at {t:.4f} s to put a boundary in")
    s = segs[i]
    if not (s.start + MIN_SEGMENT_S <= t <= s.end - MIN_SEGMENT_S):
        raise LabelEditError(f"{t:.4f} s is too close to an edge of {_singular(tier)} "
                             f"{_q(s.label)} ({s.start:.4f}-{s.end:.4f} s): a part would be "
                             f"shorter than {MIN_SEGMENT_S * 1000:g} ms")
    right = s.label if label is None else check_label(label, f"{_singular(tier)} label")
    out = tiers.with_tier(tier, _split(segs, i, t, right))
    if tier == WORDS and not tiers.has_boundary(PHONES, t):
        j = tiers.segment_at(PHONES, t)
        if j is not None:
            p = tiers.phones[j]
            if not (p.start + MIN_SEGMENT_S <= t <= p.end - MIN_SEGMENT_S):
                raise LabelEditError(f"{t:.4f} s is too close to an edge of phone "
                                     f"{_q(p.label)}, which a word boundary there would split")
            out = out.with_tier(PHONES, _split(tiers.phones, j, t, p.label))
    return out


def delete_boundary(tiers: Tiers, tier: str, t: float, keep: str = "left") -> Tiers:
    """Remove the boundary at ``t`` on ``tier``, merging the segments either side into one
    that keeps the label of the ``keep`` one (``"left"``, the default, or ``"right"``).
    Refused at a tier's outer edge (nothing to merge with) and for a phone boundary that is
    also a word boundary (delete the word boundary first). The phone boundary under a
    deleted word boundary stays."""
    if keep not in ("left", "right"):
        raise ValueError(f"keep is {_q(keep)}, expected 'left' or 'right'")
    segs = tiers.tier(tier)
    left, right = _ends_starts(segs, t)
    if left is None and right is None:
        raise LabelEditError(f"there is no {_singular(tier)} boundary at {t:.4f} s")
    if left is None or right is None:
        raise LabelEditError(f"the {_singular(tier)} boundary at {t:.4f} s is an outer edge: "
                             f"there is no {_singular(tier)} on its "
                             f"{'left' if left is None else 'right'} to merge with")
    if tier == PHONES and tiers.has_boundary(WORDS, t):
        raise LabelEditError(f"the phone boundary at {t:.4f} s is also a word boundary: "
                             "delete it on the word tier first")
    a, b = segs[left], segs[right]
    merged = Segment((a if keep == "left" else b).label, a.start, b.end)
    return tiers.with_tier(tier, [*segs[:left], merged, *segs[right + 1:]])


# -- labels ---------------------------------------------------------------------------------
def rename(tiers: Tiers, tier: str, index: int, label: str) -> Tiers:
    """Give segment ``index`` of ``tier`` the label ``label`` (refused when empty)."""
    segs = tiers.tier(tier)
    if not 0 <= index < len(segs):
        raise LabelEditError(f"there is no {_singular(tier)} {index + 1} "
                             f"(the tier has {len(segs)})")
    text = check_label(label, f"{_singular(tier)} label")
    s = segs[index]
    return tiers.with_tier(tier, [*segs[:index], Segment(text, s.start, s.end),
                                  *segs[index + 1:]])


def split_word(tiers: Tiers, index: int, labels: Sequence[str],
               times: Sequence[float] | None = None) -> Tiers:
    """Replace the phones inside word ``index`` by ``labels``, evenly spread over the word,
    or with boundaries at ``times`` (one fewer than the labels, increasing, inside the word).
    The word's edges become phone boundaries; phones outside the word are kept. Refused when
    a phone straddles an edge of the word."""
    words = tiers.words
    if not 0 <= index < len(words):
        raise LabelEditError(f"there is no word {index + 1} (the tier has {len(words)})")
    w = words[index]
    names = [check_label(x, "phone label") for x in labels]
    if not names:
        raise LabelEditError(f"give the phones of {_q(w.label)}: no label was given")
    if times is None:
        cuts = list(np.linspace(w.start, w.end, len(names) + 1)[1:-1])
    else:
        cuts = [float(x) for x in times]
        if len(cuts) != len(names) - 1:
            raise LabelEditError(f"{len(names)} phones need {len(names) - 1} boundaries inside "
                                 f"{_q(w.label)}, not {len(cuts)}")
    edges = [w.start, *cuts, w.end]
    if not all(np.isfinite(edges)) or np.any(np.diff(edges) < MIN_SEGMENT_S):
        raise LabelEditError(
            f"the boundaries {', '.join(f'{x:.4f}' for x in cuts)} s are not increasing "
            f"inside {_q(w.label)} ({w.start:.4f}-{w.end:.4f} s), each phone at least "
            f"{MIN_SEGMENT_S * 1000:g} ms long")
    for p in tiers.phones:
        if any(p.start < edge - SAME_S and p.end > edge + SAME_S for edge in (w.start, w.end)):
            raise LabelEditError(
                f"phone {_q(p.label)} ({p.start:.4f}-{p.end:.4f} s) runs over an edge of "
                f"{_q(w.label)} ({w.start:.4f}-{w.end:.4f} s): move its boundary first")
    before = [p for p in tiers.phones if p.end <= w.start + SAME_S]
    after = [p for p in tiers.phones if p.start >= w.end - SAME_S]
    new = [Segment(n, a, b) for n, a, b in zip(names, edges[:-1], edges[1:], strict=True)]
    return tiers.with_tier(PHONES, [*before, *new, *after])


# -- snapping -------------------------------------------------------------------------------
#: how far a dragged boundary looks for a landmark to snap to (s)
SNAP_S = 0.005


def zero_crossings(audio: np.ndarray, rate: float, t0: float, lo: float, hi: float
                   ) -> np.ndarray:
    """The times (s) in ``[lo, hi]`` where the audio changes sign (between two samples, at
    the one nearer zero)."""
    n = len(audio)
    i0 = max(int(np.floor((lo - t0) * rate)), 0)
    i1 = min(int(np.ceil((hi - t0) * rate)) + 1, n)
    if i1 - i0 < 2:
        return np.zeros(0)
    a = np.asarray(audio[i0:i1], dtype=float)
    k = np.nonzero(np.signbit(a[:-1]) != np.signbit(a[1:]))[0]
    k = k + (np.abs(a[k + 1]) < np.abs(a[k]))
    return t0 + (i0 + k) / rate


def velocity_minima(times: np.ndarray, values: np.ndarray, lo: float, hi: float
                    ) -> np.ndarray:
    """The times (s) in ``[lo, hi]`` where a channel's speed (the absolute
    :func:`core.kinematics.velocity`) has a local minimum: where a movement turns or
    rests."""
    sel = np.nonzero((times >= lo) & (times <= hi))[0]
    if sel.size < 3:
        return np.zeros(0)
    i0, i1 = max(sel[0] - 1, 0), min(sel[-1] + 2, len(times))
    v = np.abs(velocity(times[i0:i1], np.asarray(values[i0:i1], dtype=float)))
    inner = (v[1:-1] <= v[:-2]) & (v[1:-1] <= v[2:]) & np.isfinite(v[1:-1])
    t = times[i0 + 1:i1 - 1][inner]
    return t[(t >= lo) & (t <= hi)]


def snap_time(rec: Recording, t: float, channel: str | None = None,
              within: float = SNAP_S) -> tuple[float, str | None]:
    """The landmark nearest ``t`` within ``within`` s: a zero crossing of the recording's
    audio or a velocity minimum of ``channel``, and what it is (None, with ``t``, when
    there is none)."""
    found: list[tuple[float, str]] = []
    if rec.audio is not None and rec.audio_rate:
        found += [(float(x), "a zero crossing of the audio") for x in zero_crossings(
            rec.audio, rec.audio_rate, rec.t0, t - within, t + within)]
    if channel is not None and channel in rec.channels:
        found += [(float(x), f"a velocity minimum of {channel}") for x in velocity_minima(
            rec.times, rec.channels[channel], t - within, t + within)]
    if not found:
        return float(t), None
    return min(found, key=lambda f: abs(f[0] - t))


def fill_pauses(tiers: Tiers, label: str = "#") -> Tiers:
    """The phone tier with every gap in it (before the first phone, between phones, after
    the last; the whole signal when it has none) filled by a pause ``label``, so that it
    covers the signal."""
    text = check_label(label, "pause label")
    out: list[Segment] = []
    at = tiers.start
    for p in tiers.phones:
        if p.start - at > SAME_S:
            out.append(Segment(text, at, p.start))
        out.append(Segment(p.label, p.start, p.end))
        at = p.end
    if tiers.end - at > SAME_S:
        out.append(Segment(text, at, tiers.end))
    return tiers.with_tier(PHONES, out)
