"""Write ``ag501_segmented.json``: the AG501 sweep with its words "spala" and "skavi" split
into phones, so that it can be fitted.

    .venv/bin/python sessions/make_ag501_segmented.py

The sweep has word times and no phones (data/PROVENANCE.md), and no audio, so the phone
boundaries are placed at kinematic landmarks, with :mod:`core.label_edits` (the functions
the window's tier editing calls): each boundary sits where the articulator that makes the
consonant is half-way (50 %) between its extreme in the segment before and its extreme in
the segment after, as MVIEW's gesture landmarks are taken at a share of a movement. The
lip aperture LO marks /p/ and /v/ (its closure minimum against the vowels' maxima), the jaw
opening JO marks /s/, /k/ and /l/ (the tongue sensors are not mapped channels, and the jaw
carries the tongue up for them). The extremes are looked for in the spans of
:data:`LANDMARKS`, chosen by eye on the traces. The stretches between and around the words
are speech that has no labels; they are filled with the rest class ``#`` so that the phone
tier covers the signal, and the session fits only the frames of "spala" (its fit span); the
rest of the sweep, "skavi" included, validates. The labels are stored in the session as
edited labels: the sweep's labels file is not changed.
"""

from __future__ import annotations

import sys
from pathlib import Path

import numpy as np

HERE = Path(__file__).resolve().parent
sys.path.insert(0, str(HERE.parent))

from core import label_edits as le  # noqa: E402
from core.labels import LabelMap  # noqa: E402
from core.preset import Preset  # noqa: E402
from core.session import Session  # noqa: E402

SWEEP = HERE.parent / "data" / "ag501" / "0021.pos"
OUT = HERE / "ag501_segmented.json"

#: per word: its phones, and per boundary the channel and the spans (s) holding the extreme
#: before it and the extreme after it (a maximum and a minimum, in either order)
LANDMARKS = {
    "spala": (["s", "p", "a", "l", "a"], [
        ("LO", (6.46, 6.60), (6.62, 6.76)),  # s | p: the lips close
        ("LO", (6.62, 6.76), (6.78, 6.95)),  # p | a: the lips open
        ("JO", (6.78, 6.95), (7.05, 7.20)),  # a | l: the jaw rises
        ("JO", (7.05, 7.20), (7.22, 7.38)),  # l | a: the jaw lowers
    ]),
    "skavi": (["s", "k", "a", "v", "i"], [
        ("JO", (15.33, 15.42), (15.44, 15.56)),  # s | k: the jaw rises into /k/
        ("JO", (15.44, 15.56), (15.60, 15.75)),  # k | a: the jaw lowers
        ("LO", (15.60, 15.75), (15.78, 15.88)),  # a | v: the lower lip meets the teeth
        ("LO", (15.78, 15.88), (15.88, 15.96)),  # v | i: it leaves them
    ]),
}
GROUPS = {"s": "S", "p": "P", "a": "AA", "l": "L", "k": "K", "v": "V", "i": "IY"}
NOTES = ("labels segmented in coartic: the words 'spala' and 'skavi' (times from the ag501 "
         "package's metadata) split into phones with core.label_edits "
         "(sessions/make_ag501_segmented.py), each boundary at the half-way point of the lip "
         "aperture (LO: /p/, /v/) or the jaw opening (JO: /s/, /k/, /l/) between its extremes "
         "either side; the unlabelled speech between the words is '#'. Fitted on 'spala' only.")


def halfway(times: np.ndarray, values: np.ndarray, before: tuple[float, float],
            after: tuple[float, float]) -> float:
    """The time between the extreme of ``values`` in ``before`` and the opposite extreme in
    ``after`` where ``values`` crosses half-way between the two (linearly interpolated)."""
    def span(s: tuple[float, float]) -> np.ndarray:
        return np.nonzero((times >= s[0]) & (times <= s[1]))[0]

    a, b = span(before), span(after)
    rising = np.mean(values[b]) > np.mean(values[a])
    i = a[np.argmin(values[a])] if rising else a[np.argmax(values[a])]
    j = b[np.argmax(values[b])] if rising else b[np.argmin(values[b])]
    level = 0.5 * (values[i] + values[j])
    seg = values[i:j + 1] - level
    k = int(np.nonzero(np.signbit(seg[:-1]) != np.signbit(seg[1:]))[0][0])
    frac = seg[k] / (seg[k] - seg[k + 1])
    return float(times[i + k] + frac * (times[i + k + 1] - times[i + k]))


def segmented(rec: object) -> le.Tiers:
    """The sweep's tiers with both words split at the landmarks, the gaps as ``#``."""
    tiers = le.Tiers.of(rec)
    for index, word in enumerate(tiers.words):
        labels, rules = LANDMARKS[word.label]
        cuts = [round(halfway(rec.times, rec.channels[ch], b, a), 4) for ch, b, a in rules]
        tiers = le.split_word(tiers, index, labels, cuts)
    return le.fill_pauses(tiers, "#")


def main() -> int:
    session = Session.new(Preset.load(HERE / "demo_preset.json"))
    session.label_map = LabelMap(groups=dict(GROUPS))
    ref, rec = session.open_recording(SWEEP)
    tiers = segmented(rec)
    ref.edited_labels = tiers.to_json()
    words = tiers.words
    ref.fit_span = (words[0].start, words[0].end)
    session.add(ref)
    session.fit_channels = ["LO", "JO"]
    session.settings.min_tokens = 1  # one word: a phone has one or two tokens
    # the frames outside "spala" validate, but they are unsegmented speech labelled "#": no
    # judge of the fit, so the guard does not hold the seed on them
    session.settings.guard_validation = False
    session.extras["notes"] = NOTES
    session.save(OUT)
    for p in tiers.phones:
        if p.label != "#":
            print(f"{p.label:>2}  {p.start:8.4f} {p.end:8.4f} s  ({p.duration * 1000:.0f} ms)")
    print(f"wrote {OUT}")
    return 0


if __name__ == "__main__":
    sys.exit(main())
