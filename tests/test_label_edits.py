"""Label edits (core.label_edits) on the bundled recordings: boundaries moved, inserted and
deleted, segments renamed, words split into phones, the tiers kept consistent."""

from __future__ import annotations

import numpy as np
import pytest

from core import label_edits as le
from core.label_edits import PHONES, WORDS, LabelEditError, Tiers
from core.loaders import load_recording
from tests.paths import DATA, MOCHA

AG501 = DATA / "ag501" / "0021.pos"


@pytest.fixture(scope="module")
def mocha():
    return load_recording(MOCHA)


@pytest.fixture(scope="module")
def ag501():
    return load_recording(AG501)


def consistent(t: Tiers) -> None:
    """Each tier in order, inside the signal, no segment shorter than the least; every word
    boundary inside the phones' span a phone boundary."""
    for name in (PHONES, WORDS):
        segs = t.tier(name)
        for a, b in zip(segs, segs[1:], strict=False):
            assert a.end <= b.start + le.SAME_S
        for s in segs:
            assert t.start - 1e-9 <= s.start and s.end <= t.end + 1e-9
            assert s.end - s.start >= le.MIN_SEGMENT_S - 1e-9
    if t.phones:
        pb = t.boundaries(PHONES)
        for b in t.boundaries(WORDS):
            if t.phones[0].start <= b <= t.phones[-1].end:
                assert np.min(np.abs(pb - b)) <= le.SAME_S, b


def test_tiers_of_a_recording_are_copies(hprc_recording):
    t = Tiers.of(hprc_recording)
    assert [s.label for s in t.phones] == [s.label for s in hprc_recording.phones]
    assert t.end == hprc_recording.end
    t.phones[0].label = "changed"
    assert hprc_recording.phones[0].label != "changed"
    consistent(Tiers.of(hprc_recording))


def test_moving_a_phone_boundary_changes_both_neighbours(hprc_recording):
    t = Tiers.of(hprc_recording)
    b_start = t.phones[3].start  # AH0 | B at 0.27 s, also the THE | BIRCH word boundary
    assert t.phones[3].label == "B" and t.has_boundary(WORDS, b_start)
    moved = le.move_boundary(t, PHONES, b_start, b_start + 0.02)
    assert moved.phones[2].end == moved.phones[3].start == pytest.approx(b_start + 0.02)
    # a word boundary is a phone boundary: the word tier moved with it
    assert moved.words[1].end == moved.words[2].start == pytest.approx(b_start + 0.02)
    assert t.phones[3].start == b_start  # the old tiers are as they were
    consistent(moved)


def test_a_phone_only_boundary_leaves_the_words(hprc_recording):
    t = Tiers.of(hprc_recording)
    x = t.phones[4].start  # B | ER1, inside BIRCH
    assert not t.has_boundary(WORDS, x)
    moved = le.move_boundary(t, PHONES, x, x - 0.03)
    assert moved.words == t.words
    assert moved.phones[3].end == pytest.approx(x - 0.03)


def test_a_boundary_past_its_neighbour_is_refused_or_stopped(hprc_recording):
    t = Tiers.of(hprc_recording)
    x = t.phones[4].start  # B 0.27-0.37 | ER1 0.37-0.489
    b = t.phones[3].start
    with pytest.raises(LabelEditError,
                       match=f"would pass the start of phone \u201cB\u201d at {b:.4f} s"):
        le.move_boundary(t, PHONES, x, 0.2)
    stopped = le.move_boundary(t, PHONES, x, 0.2, clamp=True)
    assert stopped.phones[3].duration == pytest.approx(le.MIN_SEGMENT_S)
    with pytest.raises(LabelEditError, match="end of phone \u201cER1\u201d"):
        le.move_boundary(t, PHONES, x, 0.6)
    with pytest.raises(LabelEditError, match="no phone boundary at 0.3000 s"):
        le.move_boundary(t, PHONES, 0.3, 0.31)
    consistent(stopped)


def test_the_signal_edges_hold(hprc_recording):
    t = Tiers.of(hprc_recording)
    e = t.phones[-1].end
    last = le.move_boundary(t, PHONES, e, t.end + 1.0, clamp=True)
    assert last.phones[-1].end == t.end
    with pytest.raises(LabelEditError, match="the start of the signal"):
        le.move_boundary(t, PHONES, 0.0, -0.5)
    # the first boundary may move inwards: the sentence starts later
    later = le.move_boundary(t, PHONES, 0.0, 0.05)
    assert later.phones[0].start == pytest.approx(0.05) and later.words[0].start == 0.05
    consistent(later)


def test_insert_splits_a_phone_and_names_the_new_part(mocha):
    t = Tiers.of(mocha)
    i = t.segment_at(PHONES, 0.55)
    s = t.phones[i]
    out = le.insert_boundary(t, PHONES, 0.55, "z")
    assert len(out.phones) == len(t.phones) + 1
    assert (out.phones[i].label, out.phones[i].start, out.phones[i].end) == (s.label, s.start,
                                                                             0.55)
    assert (out.phones[i + 1].label, out.phones[i + 1].end) == ("z", s.end)
    same = le.insert_boundary(t, PHONES, 0.55)
    assert same.phones[i + 1].label == s.label
    with pytest.raises(LabelEditError, match=f"boundary at {s.start:.4f} s already"):
        le.insert_boundary(t, PHONES, s.start)
    with pytest.raises(LabelEditError, match="empty phone label"):
        le.insert_boundary(t, PHONES, 0.55, "  ")
    consistent(out)


def test_a_word_boundary_inserted_splits_the_phone_under_it(hprc_recording):
    t = Tiers.of(hprc_recording)
    x = 0.45  # inside ER1 of BIRCH
    out = le.insert_boundary(t, WORDS, x, "CH")
    assert [w.label for w in out.words[2:4]] == ["BIRCH", "CH"]
    assert out.has_boundary(PHONES, x)
    assert [p.label for p in out.phones[4:6]] == ["ER1", "ER1"]
    consistent(out)


def test_delete_merges_and_keeps_the_stated_label(hprc_recording):
    t = Tiers.of(hprc_recording)
    x = t.phones[4].start  # B | ER1
    left = le.delete_boundary(t, PHONES, x)
    assert len(left.phones) == len(t.phones) - 1
    assert (left.phones[3].label, left.phones[3].start, left.phones[3].end) == (
        "B", t.phones[3].start, t.phones[4].end)
    assert le.delete_boundary(t, PHONES, x, keep="right").phones[3].label == "ER1"
    with pytest.raises(LabelEditError, match="also a word boundary"):
        le.delete_boundary(t, PHONES, t.phones[3].start)
    with pytest.raises(LabelEditError, match="outer edge"):
        le.delete_boundary(t, PHONES, t.phones[-1].end)
    words = le.delete_boundary(t, WORDS, t.words[2].end)  # BIRCH | CANOE
    assert words.words[2].label == "BIRCH" and words.words[2].end == t.words[3].end
    assert words.phones == t.phones  # the phone boundary stays
    consistent(words)


def test_rename_refuses_an_empty_label(mocha):
    t = Tiers.of(mocha)
    out = le.rename(t, PHONES, 3, " D ")
    assert out.phones[3].label == "D" and t.phones[3].label == "dh"
    with pytest.raises(LabelEditError, match="an empty phone label is not allowed"):
        le.rename(t, PHONES, 3, "")
    with pytest.raises(LabelEditError, match="no phone 99"):
        le.rename(t, PHONES, 98, "x")


def test_split_a_word_of_the_ag501_sweep(ag501):
    t = Tiers.of(ag501)
    assert not t.phones
    even = le.split_word(t, 0, ["s", "p", "a", "l", "a"])
    w = t.words[0]
    assert [p.label for p in even.phones] == ["s", "p", "a", "l", "a"]
    assert even.phones[0].start == w.start and even.phones[-1].end == w.end
    assert np.allclose([p.duration for p in even.phones], w.duration / 5)
    cuts = [6.55, 6.62, 6.70, 7.20]
    at = le.split_word(even, 0, ["s", "p", "a", "l", "a"], cuts)
    assert [p.start for p in at.phones[1:]] == cuts
    both = le.fill_pauses(le.split_word(at, 1, ["s", "k", "a", "v", "i"]))
    assert [p.label for p in both.phones] == ["#", "s", "p", "a", "l", "a", "#", "s", "k",
                                              "a", "v", "i", "#"]
    assert both.phones[0].start == 0.0 and both.phones[-1].end == ag501.end
    consistent(both)
    with pytest.raises(LabelEditError, match="need 4 boundaries"):
        le.split_word(t, 0, ["s", "p", "a", "l", "a"], [6.6])
    with pytest.raises(LabelEditError, match="not increasing"):
        le.split_word(t, 0, ["s", "p", "a"], [7.0, 6.6])
    with pytest.raises(LabelEditError, match="empty phone label"):
        le.split_word(t, 0, ["s", ""])


def test_split_refuses_a_phone_over_the_word_edge(hprc_recording):
    t = Tiers.of(hprc_recording)
    shifted = le.delete_boundary(le.delete_boundary(t, WORDS, t.words[2].end), PHONES,
                                 t.words[2].end)  # CH now runs over BIRCH's old end
    cut = le.insert_boundary(shifted, WORDS, t.words[2].end - 0.05)
    with pytest.raises(LabelEditError, match="runs over an edge"):
        le.split_word(le.Tiers(shifted.phones, cut.words, t.start, t.end), 2, ["b", "er"])


def test_the_recording_follows_the_tiers(hprc_recording):
    t = Tiers.of(hprc_recording)
    x = t.phones[0].end
    moved = le.move_boundary(t, PHONES, x, x + 0.03)  # the first pause grows: the rest moves
    rec = moved.apply(hprc_recording)
    assert rec.phones[0].end == pytest.approx(x + 0.03) == rec.words[0].end
    assert hprc_recording.phones[0].end == x
    assert rec.rest_default["LO"] != hprc_recording.rest_default["LO"]


def test_json_round_trip_and_checks(hprc_recording):
    t = le.rename(Tiers.of(hprc_recording), PHONES, 1, "D")
    back = le.tiers_from_json(t.to_json(), t.start, t.end, "edited_labels")
    assert back == t
    data = t.to_json()
    data["phones"][2][2] = data["phones"][3][2]
    with pytest.raises(ValueError, match=r"edited_labels.phones\[3\].*overlaps"):
        le.tiers_from_json(data, t.start, t.end, "edited_labels")
    data = t.to_json()
    data["words"][-1][2] = 5.0
    with pytest.raises(ValueError, match="outside the signal"):
        le.tiers_from_json(data, t.start, t.end, "edited_labels")


def test_snapping_finds_zero_crossings_and_velocity_minima(mocha, ag501):
    t, what = le.snap_time(mocha, 0.5012)
    a = mocha.audio
    k = int(round(t * mocha.audio_rate))
    assert what == "a zero crossing of the audio" and abs(t - 0.5012) <= le.SNAP_S
    near = a[k - 1:k + 2]  # the audio changes sign there
    assert near.min() <= 0 <= near.max()
    # no audio in the AG501 sweep: a velocity minimum of the channel
    t2, what2 = le.snap_time(ag501, 6.63, "LO", within=0.02)
    assert what2 == "a velocity minimum of LO" and abs(t2 - 6.63) <= 0.02
    lo = ag501.channels["LO"]
    i = int(round(t2 * ag501.rate))
    v = np.abs(np.gradient(lo, ag501.times))
    assert v[i] <= v[i - 1] and v[i] <= v[i + 1]
    assert le.snap_time(ag501, 6.63) == (6.63, None)
