"""Write the demo sessions and their starting preset from phonetic knowledge (not fitted).

    .venv/bin/python sessions/make_demo.py

Targets are displacements from each recording's rest value, in mm. The rules of thumb:
bilabials (/p b m/) close the lips and resist coarticulation (k_R = 1), and so does the
labiodental /f/ (the lower lip meets the upper teeth); rounded vowels and /w/ protrude the
lips and narrow the mouth; open vowels open the jaw and the lips; /s z/ raise the jaw;
/ch/ and /r/ round a little; the rest class holds the rest position and resists too, which
ends the resistance chains at the utterance's edges. Consonants have narrower dominance
(larger q) than vowels. The label map sends MOCHA's and the EMU database's labels to the
ARPAbet names of the HPRC sentence, so the three speakers share one inventory.

Writes ``demo_preset.json`` (the seed), ``demo.json`` (all bundled recordings; the AG501
sweep has no phone labels, so it is shown but not fitted) and ``hprc.json`` (the HPRC
sentence alone, every frame fitted: the paper's in-sample accuracy).

The demo session judges every refinement on what it was not fitted on: the HPRC and EMU
sentences are fitted on their first two thirds (their last thirds validate), and the MOCHA
sentence, another speaker, only validates. Its settings: the targets alone, pulled towards
the seed (lambda = 10^4 frames' worth), an offset per recording, and the validation guard (a
channel the fit makes worse on validation keeps the seed).
"""

from __future__ import annotations

import sys
from pathlib import Path

HERE = Path(__file__).resolve().parent
sys.path.insert(0, str(HERE.parent))

from core.labels import LabelMap  # noqa: E402
from core.preset import Preset  # noqa: E402
from core.session import VALIDATE, WILDCARD, ParamBound, Session  # noqa: E402

DATA = HERE.parent / "data"
RECORDINGS = [
    DATA / "hprc" / "F01_B01_S01_R01_N.mat",
    DATA / "emu_ema" / "dfgspp_mo1_prosody_0020_bndl.json",
    DATA / "mocha" / "fsew0_001.ema",
    DATA / "ag501" / "0021.pos",
]

#: MOCHA (fsew0) and EMU (German SAMPA) labels -> the ARPAbet inventory
GROUPS = {
    # MOCHA-TIMIT
    "dh": "DH", "i": "IH", "s": "S", "w": "W", "@": "AH", "z": "Z", "ii": "IY", "iy": "IY",
    "f": "F", "r": "R", "uh": "AH",
    # EMU 'ema' (German SAMPA)
    "&p:": "#", "i:": "IY", "a:": "AA", "a": "AA", "6": "AH", "b": "B", "aI": "AY",
    "t": "T", "I": "IH", "n": "N", "k": "K", "p": "P", "l": "L", "E": "EH",
}

# phoneme: (LO, ULO, LLO, ULP, LLP, LW, JO) target displacements from rest, mm
TARGETS = {
    "#": (0, 0, 0, 0, 0, 0, 0),
    "B": (-8, -1, 6, 0.5, 0, 0, -1), "P": (-8, -1, 6, 0.5, 0, 0, -1),
    "M": (-8, -1, 6, 0.5, 0, 0, -1),
    "F": (-5, 0, 4, 0, -1, 0, -1),
    "W": (-4, 0, 2, 3, 3, -4, 0),
    "UW": (-2, 0, 1, 2.5, 2.5, -4, 1), "R": (-1, 0, 0.5, 1, 1, -1, 0),
    "CH": (-2, 0, 1, 2, 2, -2, -1),
    "AA": (7, 1, -6, 0, -1, 1, 6), "AE": (6, 1, -5, -0.5, -1, 2, 5),
    "AY": (6, 1, -5, 0, -1, 1, 5), "AH": (3, 0.5, -2.5, 0, 0, 0, 2),
    "EH": (4, 0.5, -3.5, -0.5, -0.5, 1, 3), "ER": (1, 0, -1, 1, 1, -1, 1),
    "IH": (2, 0, -2, -0.5, -0.5, 1, 1), "IY": (1, 0, -1, -1, -1, 2, 0.5),
    "S": (-1, 0, 1, 0, 0, 0, -2), "Z": (-1, 0, 1, 0, 0, 0, -2),
    "DH": (1, 0, -1, 0, 0, 0, 0), "D": (0, 0, 0, 0, 0, 0, 0), "T": (0, 0, 0, 0, 0, 0, 0),
    "N": (0, 0, 0, 0, 0, 0, 0), "L": (0, 0, 0, 0, 0, 0, 0),
    "K": (1, 0, -1, 0, 0, 0, 1), "NG": (1, 0, -1, 0, 0, 0, 1),
}
CHANNELS = ("LO", "ULO", "LLO", "ULP", "LLP", "LW", "JO")
RESISTANT = {"#", "B", "P", "M", "F"}
VOWELS = {"UW", "AA", "AE", "AY", "AH", "EH", "ER", "IH", "IY"}

# sensible bounds: targets within a physiological range per channel (mm from rest)
T_RANGE = {"LO": (-25, 20), "ULO": (-8, 8), "LLO": (-20, 20), "ULP": (-8, 10),
           "LLP": (-10, 12), "LW": (-15, 10), "JO": (-10, 20)}


def seed_preset() -> Preset:
    p = Preset(label_map=LabelMap(groups=dict(GROUPS)))
    for ph, targets in TARGETS.items():
        q = 15.0 if ph in VOWELS else 25.0
        for ch, t in zip(CHANNELS, targets, strict=True):
            p.set(ph, ch, "T", float(t))
            p.set(ph, ch, "q_bw", q)
            p.set(ph, ch, "q_fw", q)
            p.set(ph, ch, "c_bw", 1.0)
            p.set(ph, ch, "c_fw", 1.0)
            p.set(ph, ch, "k_R", 1.0 if ph in RESISTANT else 0.0)
    p.provenance = {"source": "sessions/make_demo.py: starting values from phonetic "
                              "knowledge (not fitted)"}
    return p


def make_session(preset: Preset, recordings: list[Path], path: Path) -> Session:
    s = Session.new(preset.copy())
    s.path = path
    for rec in recordings:
        s.add_recording(rec)
    for ch, (lo, hi) in T_RANGE.items():
        s.set_bound(WILDCARD, ch, "T", ParamBound(lo, hi, True, None))
    # the rest target is fitted too, within +-10 mm: a recording's rest value is the median
    # of its pauses, where the lips are not at one place (open before an utterance, closed
    # after it), and with an offset per recording taking the common level, the rest target
    # is what sets pauses apart from speech. bench/generalise.py, held out: +1.7 % against
    # the seed with it free, -1.6 % (one part 42 % worse) with it fixed at the rest value
    s.set_bound("#", WILDCARD, "T", ParamBound(-10, 10, True, None))
    # targets need not sit at the segment's midpoint (a sentence's contexts are asymmetric):
    # the offset is free within +-50 ms (the trust box); the model keeps it inside the segment
    s.set_bound(WILDCARD, WILDCARD, "dt", ParamBound(-0.5, 0.5, True, 0.05))
    s.set_bound("#", WILDCARD, "dt", ParamBound(-0.5, 0.5, False, 0.05))
    for name in ("q_bw", "q_fw"):
        s.set_bound(WILDCARD, WILDCARD, name, ParamBound(1.0, 500.0, True, None))
    for name in ("c_bw", "c_fw"):
        s.set_bound(WILDCARD, WILDCARD, name, ParamBound(0.5, 3.0, True, None))
    s.fit_channels = ["LO"]
    s.settings.max_time_s = 60.0
    return s


#: the share of a fitted demo sentence that is fitted (from its start); the rest validates
FIT_SHARE = 2 / 3


def make_demo(preset: Preset) -> Session:
    demo = make_session(preset, RECORDINGS, HERE / "demo.json")
    demo.fit_channels = list(CHANNELS)
    pairs, problems = demo.load_all()
    assert not problems, problems
    for ref, rec in pairs:
        if rec.format.startswith("mocha"):
            ref.role = VALIDATE
        elif rec.phones:
            t0, t1 = float(rec.times[0]), float(rec.end)
            ref.fit_span = (t0, round(t0 + FIT_SHARE * (t1 - t0), 3))
    for name in ("q_bw", "q_fw", "c_bw", "c_fw", "dt"):
        b = demo.bound(WILDCARD, WILDCARD, name)
        demo.set_bound(WILDCARD, WILDCARD, name, ParamBound(b.lower, b.upper, False, b.trust))
    # the prior, in frames' worth of evidence per trust half-width: 10^4 against the ~1,100
    # frames the demo fits holds the targets near the seed (the pull schema 2's lambda = 10
    # had, see core/schema.py); Cross-validate needs five sentences and keeps the seed here
    demo.settings.reg_lambda = 1e4
    # the three speakers' rates differ (12.2, 8.3 and 10.6 phones/s) mostly by language and
    # by EMU's long final /n/, not by how fast one speaker talks: the targets' rate
    # dependence is not fitted (on it: validation LO 2.75 mm instead of 2.70, twice the time)
    demo.settings.fit_rate = False
    return demo


def make_hprc(preset: Preset) -> Session:
    """The HPRC sentence alone, every frame fitted and every phoneme its own values however
    few its tokens: the paper's in-sample accuracy, not a preset for new speech."""
    hprc = make_session(preset, RECORDINGS[:1], HERE / "hprc.json")
    hprc.settings.min_tokens = 1
    return hprc


def main() -> None:
    preset = seed_preset()
    preset.save(HERE / "demo_preset.json")
    make_demo(preset).save(HERE / "demo.json")
    make_hprc(preset).save(HERE / "hprc.json")
    print("wrote", ", ".join(p.name for p in (HERE / "demo_preset.json", HERE / "demo.json",
                                              HERE / "hprc.json")))


if __name__ == "__main__":
    main()
