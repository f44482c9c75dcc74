"""Label checks at the signal's edges, for any segments: never silent corruption."""

from __future__ import annotations

from pathlib import Path

from hypothesis import given, settings
from hypothesis import strategies as st

from core.errors import FormatError
from core.loaders._common import check_segments
from core.recording import Segment

P = Path("x.lab")
times = st.floats(min_value=-2.0, max_value=5.0, allow_nan=False).map(lambda v: round(v, 3))


@settings(max_examples=300, deadline=None)
@given(st.lists(st.tuples(st.sampled_from(["a", "sil", "p"]), times, times), max_size=8))
def test_checked_segments_are_inside_ordered_and_disjoint(raw):
    segs = [Segment(lab, a, b) for lab, a, b in raw]
    try:
        out, warnings = check_segments(P, segs, 0.0, 3.0, "phone")
    except FormatError as exc:
        msg = str(exc)
        assert msg.startswith("x.lab: ") and "\n" not in msg
        assert any(k in msg for k in ("outside the signal", "overlap", "ends before"))
        return
    for s in out:
        assert 0.0 <= s.start < s.end <= 3.0
    for a, b in zip(out, out[1:], strict=False):
        assert a.end <= b.start
    # nothing vanishes or changes without a warning
    kept = {(s.label, s.start, s.end) for s in out}
    for s in segs:
        if (s.label, s.start, s.end) not in kept:
            assert any(s.label in w for w in warnings)


def test_edges_touching_the_signal_bounds_are_kept_exactly():
    segs = [Segment("sil", 0.0, 0.5), Segment("a", 0.5, 3.0)]
    out, warnings = check_segments(P, segs, 0.0, 3.0, "phone")
    assert out == segs and warnings == []


def test_adjacent_boundaries_that_differ_by_rounding_are_joined():
    segs = [Segment("a", 0.0, 0.50004), Segment("b", 0.5, 1.0)]
    out, _ = check_segments(P, segs, 0.0, 3.0, "phone")
    assert out[1].start == out[0].end == 0.50004
