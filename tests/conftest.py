"""Shared fixtures: the bundled recordings and demo sessions, loaded once per test run."""

from __future__ import annotations

from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parents[1]
DATA = ROOT / "data"
SESSIONS = ROOT / "sessions"
HPRC = DATA / "hprc" / "F01_B01_S01_R01_N.mat"
MOCHA = DATA / "mocha" / "fsew0_001.ema"
EMU = DATA / "emu_ema" / "dfgspp_mo1_prosody_0020_bndl.json"


@pytest.fixture(scope="session")
def demo_preset():
    from core.preset import Preset

    return Preset.load(SESSIONS / "demo_preset.json")


@pytest.fixture(scope="session")
def hprc_session():
    """sessions/hprc.json (the HPRC sentence alone). Treat as read-only: copy to change."""
    from core.session import Session

    return Session.load(SESSIONS / "hprc.json")


@pytest.fixture(scope="session")
def hprc_recording(hprc_session):
    recs, problems = hprc_session.load_recordings()
    assert not problems, problems
    return recs[0]
