"""Tables written by array operations are the text %-formatting gives, byte for byte."""

from __future__ import annotations

import numpy as np

from core import animation
from core.preset import Preset
from core.tabletext import Const, Fixed, Int, _percent_text, table_text
from core.timings import read_timings
from tests.paths import DATA, DEMO_PRESET


def _row_by_row(fmt: str, columns: list[np.ndarray]) -> str:
    """The reference: one `%` per row, each value rounded as the writers round it."""
    return "".join(fmt % tuple(row) for row in zip(*[c.tolist() for c in columns], strict=True))


def test_the_demo_presets_trajectories_of_the_mocha_sentence_as_row_by_row_text():
    preset = Preset.load(DEMO_PRESET)
    phones = read_timings(DATA / "mocha" / "fsew0_001.lab")
    anim = animation.animate(preset, phones, 40_000.0)  # rows beyond one block of 65,536
    cols = [anim.times] + list(anim.channels.values())
    cells = []
    for v in cols:
        cells += [Fixed(v, 6), Const(",")]
    cells[-1] = Const("\n")
    expected = _row_by_row(",".join(["%.6f"] * len(cols)) + "\n",
                           [np.round(c, 6) + 0.0 for c in cols])
    assert anim.times.size > 65_536
    assert table_text(cells, anim.times.size) == expected
    # the values span signs and magnitudes: the test covers what a row can hold
    flat = np.concatenate(cols[1:])
    assert flat.min() < -1 and flat.max() > 1


def test_signs_zeros_rounding_edges_and_integers_synthetic():
    # synthetic: the edge cases a recording does not reliably hold
    x = np.array([0.0, -0.0, 5e-7, -5e-7, -4e-7, 4e-7, 0.9999995, -0.9999995, 1234567.5,
                  -9999999.25, 12.3456785, -1e-12, 2.5e-6])
    n = x.size
    ints = np.array([0, -1, 7, 10, 99, 100, -100, 12345, -987654, 3, 1000000, 42, -42])
    small = np.arange(n) * 7 % 100
    cells = [Fixed(x), Const(";"), Int(ints), Const(" "), Int(small, 2), Const(":"),
             Fixed(x, 3), Const(" tail text\n")]
    assert table_text(cells, n) == _percent_text(cells, n) == _row_by_row(
        "%.6f;%d %02d:%.3f tail text\n",
        [np.round(x, 6) + 0.0, ints, small, np.round(x, 3) + 0.0])


def test_values_the_words_cannot_hold_fall_back_to_percent_formatting():
    x = np.array([1.0, np.nan, -np.inf, 3e12])  # synthetic: not finite, beyond 7 digits
    assert table_text([Fixed(x), Const("\n")], 4) == "1.000000\nnan\n-inf\n3000000000000.000000\n"
    assert table_text([Int(np.array([-5, 5]), 3), Const("\n")], 2) == "-05\n005\n"
    assert table_text([Const("a"), Const("\n")], 3) == "a\na\na\n"
    assert table_text([Fixed(np.zeros(0))], 0) == ""
