"""Where the tests' real inputs are: the bundled recordings and the demo sessions."""

from __future__ import annotations

from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]
DATA = ROOT / "data"
SESSIONS = ROOT / "sessions"
HPRC = DATA / "hprc" / "F01_B01_S01_R01_N.mat"
MOCHA = DATA / "mocha" / "fsew0_001.ema"
EMU = DATA / "emu_ema" / "dfgspp_mo1_prosody_0020_bndl.json"
HPRC_SESSION = SESSIONS / "hprc.json"
DEMO_PRESET = SESSIONS / "demo_preset.json"
