"""The one unit of what a person reads and types (core.units), and what uses it outside the
window: the bounds' words, the fit report's warnings."""

from __future__ import annotations

import pytest

from core import units
from core.bounds import outside_bounds, outside_text
from core.params import PARAM_NAMES
from core.report import WarningRow


@pytest.mark.parametrize("name", PARAM_NAMES)
def test_shown_and_stored_are_each_others_inverse(name):
    for v in (-0.5, 0.007, 1.0, 10000.0):
        assert units.stored(name, units.shown(name, v)) == pytest.approx(v)
    assert units.name_of_header(units.header(name)) == name


def test_a_header_in_another_unit_is_told_apart():
    assert units.header_unit_ok("dt (ms)") and units.header_unit_ok("dt")
    assert not units.header_unit_ok("dt (s)")
    assert units.header_unit_ok("q_bw (s^-c)") and units.header_unit_ok("T(mm)")
    assert not units.header_unit_ok("T (cm)")


def test_dt_is_shown_in_ms_and_the_words_use_it():
    assert units.shown("dt", 0.007) == pytest.approx(7.0)
    assert units.header("dt") == "dt (ms)" and units.header("a") == "a"
    assert units.range_text("dt", -0.5, 0.5) == "[-500, 500] ms"
    assert units.number_text("q_bw", 10000.0) == "10000"
    why = outside_text("dt", 7.0, -0.5, 0.5)
    assert why.startswith("dt = 7000 ms is outside its bounds [-500, 500] ms")
    assert "starts from 500 ms" in why
    row = WarningRow("B/LO/dt", "at its upper bound", 0.5, 0.5)
    assert row.text(row.value) == "500 ms" and row.text(None) == ""


def test_the_values_outside_their_bounds_of_the_demo_session_are_named():
    from core.session import Session
    from tests.paths import HPRC_SESSION

    s = Session.load(HPRC_SESSION)  # a copy of its own: the test changes it
    assert outside_bounds(s.preset, s.bound) == []  # the demo is inside its bounds
    ph, ch = next((p, c) for p, chans in s.preset.phonemes.items() for c in chans)
    b = s.bound(ph, ch, "dt")
    s.preset.set(ph, ch, "dt", b.upper + 0.25)
    named = outside_bounds(s.preset, s.bound)
    assert named == [f"dt of {ph} on {ch}: {(b.upper + 0.25) * 1000:g} ms, its bounds "
                     f"{units.range_text('dt', b.lower, b.upper)}"]


def test_coartic_export_warns_of_values_outside_their_bounds(tmp_path, capsys):
    import json

    from cli.main import main
    from core.session import Session
    from tests.paths import HPRC_SESSION

    s = Session.load(HPRC_SESSION)
    ph, ch = next((p, c) for p, chans in s.preset.phonemes.items() for c in chans)
    b = s.bound(ph, ch, "dt")
    s.preset.set(ph, ch, "dt", b.lower - 0.1)
    s.save(tmp_path / "s.json")
    out = tmp_path / "p.json"
    assert main(["export", str(tmp_path / "s.json"), "--out", str(out)]) == 0
    err = capsys.readouterr().err
    assert f"dt of {ph} on {ch}: {(b.lower - 0.1) * 1000:g} ms" in err
    assert json.loads(out.read_text())["phonemes"][ph][ch]["dt"] == pytest.approx(b.lower - 0.1)
