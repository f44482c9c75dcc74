"""A synthetic one-speaker corpus with a known truth, for what only such a corpus can show.

Named as synthetic everywhere it is written (``SYNTHETIC-`` file names, a README in its
folder): it is not speech. It serves the learning curves (``bench/learning_curve.py``) and
the recovery tests, where the right answer must be known.

* **The truth**: a preset (by default the demo's seed) with every speech phoneme's target
  moved by a few mm and its dominance rates by a factor (a common factor for the corpus and
  a spread per phoneme and side), and if asked its exponents and resistances.
* **The utterances**: English-like phone strings of the preset's inventory (syllables of
  optional onset consonants, a vowel and an optional coda, words of one to three syllables,
  a pause at each end and now and then between words), durations drawn per phone kind.
* **Every token** of a phoneme gets its own target, the truth's plus a Gaussian jitter (as
  no two tokens of a phoneme reach the same place), and the data get white sensor noise.
  The speaker's rest is one value per channel for the whole corpus.

Files: per utterance ``SYNTHETIC-NNN.csv`` (``time_s`` and one ``<channel>_mm`` column per
channel) and ``SYNTHETIC-NNN.lab`` (``start end label``, ``sil`` for the pauses); the truth
as ``SYNTHETIC-truth.json``; a session (``SYNTHETIC-session.json``) with the first ones to
fit and none to validate.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np

from core import model
from core.labels import REST
from core.params import PARAM_NAMES
from core.preset import Preset
from core.recording import Segment

#: relative frequencies of the consonants and vowels in the utterances (roughly English)
CONSONANTS = {"T": 7, "N": 7, "S": 6, "R": 6, "D": 5, "L": 5, "DH": 4, "K": 4, "M": 3,
              "Z": 3, "W": 3, "P": 2, "B": 2, "F": 2, "NG": 1, "CH": 1}
VOWELS = {"AH": 8, "IH": 6, "IY": 4, "EH": 4, "AE": 3, "AA": 3, "ER": 2, "AY": 2, "UW": 2}
#: mean durations (s) by kind, and the spread of their logarithm
DURATION = {"vowel": 0.11, "consonant": 0.07, "pause": 0.3}
DURATION_LOG_SD = 0.3


@dataclass(frozen=True)
class CorpusSpec:
    """How a synthetic corpus is made. Amplitudes in mm; ``rate_hz`` the sampling rate."""

    n_utterances: int = 40
    channels: tuple[str, ...] = ("LO", "LLP", "JO")
    rate_hz: float = 100.0
    target_shift_mm: float = 2.5  # sd of the truth's target moves from the seed
    rate_factor: float = 1.4  # the truth's dominance rates: the seed's times this factor ...
    rate_spread: float = 1.3  # ... times a factor per phoneme and side (log-normal, this sd)
    exponent_sd: float = 0.0  # sd of the truth's exponents c around the seed's (kept in 0.5-3)
    resistance_sd: float = 0.0  # sd of the truth's resistance k_R around the seed's (in 0-1)
    token_jitter_mm: float = 0.8  # sd of a token's target around its phoneme's
    noise_mm: float = 0.25  # sd of the white sensor noise
    words: tuple[int, int] = (4, 9)  # words per utterance
    seed: int = 0
    rest_mm: dict[str, float] = field(default_factory=lambda: {
        "LO": 12.0, "ULO": 5.0, "LLO": -7.0, "ULP": 2.0, "LLP": 1.0, "LW": 48.0, "JO": 3.0})


def truth_preset(seed: Preset, spec: CorpusSpec, rng: np.random.Generator) -> Preset:
    """The seed with its speech phonemes' targets and rates moved (see the module text)."""
    truth = seed.copy()
    for ph in sorted(seed.phonemes):
        if ph == REST:
            continue
        for ch in spec.channels:
            truth.set(ph, ch, "T", seed.get(ph, ch, "T") + rng.normal(0.0, spec.target_shift_mm))
            for name in ("q_bw", "q_fw"):
                f = spec.rate_factor * math.exp(rng.normal(0.0, math.log(spec.rate_spread)))
                truth.set(ph, ch, name, seed.get(ph, ch, name) * f)
            if spec.exponent_sd > 0:
                for name in ("c_bw", "c_fw"):
                    c = seed.get(ph, ch, name) + rng.normal(0.0, spec.exponent_sd)
                    truth.set(ph, ch, name, min(max(c, 0.5), 3.0))
            if spec.resistance_sd > 0:
                k = seed.get(ph, ch, "k_R") + rng.normal(0.0, spec.resistance_sd)
                truth.set(ph, ch, "k_R", min(max(k, 0.0), 1.0))
    truth.provenance = {"source": "synthetic truth (bench/synthetic_corpus.py)",
                        "seed": spec.seed}
    return truth


def _pick(rng: np.random.Generator, table: dict[str, int]) -> str:
    names = list(table)
    w = np.array([table[n] for n in names], float)
    return names[int(rng.choice(len(names), p=w / w.sum()))]


def utterance(rng: np.random.Generator, spec: CorpusSpec) -> list[Segment]:
    """One utterance's phones: a pause, words of syllables with pauses now and then, a
    pause."""
    labels: list[str] = ["sil"]
    n_words = int(rng.integers(spec.words[0], spec.words[1] + 1))
    for w in range(n_words):
        for _ in range(int(rng.integers(1, 4))):
            if rng.random() < 0.8:
                labels.append(_pick(rng, CONSONANTS))
            labels.append(_pick(rng, VOWELS))
            if rng.random() < 0.4:
                labels.append(_pick(rng, CONSONANTS))
        if w < n_words - 1 and rng.random() < 0.15:
            labels.append("sil")
    labels.append("sil")
    segs, t = [], 0.0
    for lab in labels:
        kind = "pause" if lab == "sil" else ("vowel" if lab in VOWELS else "consonant")
        d = DURATION[kind] * math.exp(rng.normal(0.0, DURATION_LOG_SD))
        d = round(max(d, 0.03), 3)
        segs.append(Segment(lab, round(t, 3), round(t + d, 3)))
        t += d
    return segs


def trajectories(truth: Preset, phones: list[Segment], spec: CorpusSpec,
                 rng: np.random.Generator) -> tuple[np.ndarray, dict[str, np.ndarray]]:
    """Frame times and the data per channel (mm): the truth with every token's target
    jittered, plus the speaker's rest and sensor noise."""
    end = phones[-1].end
    times = np.arange(0.0, end, 1.0 / spec.rate_hz)
    labels = [s.label for s in phones]
    start = np.array([s.start for s in phones])
    stop = np.array([s.end for s in phones])
    speech = np.array([truth.label_map(lab) != REST for lab in labels])
    out = {}
    for ch in spec.channels:
        p = truth.segment_params(labels, ch)
        p = {k: np.array(v, float) for k, v in p.items() if k in PARAM_NAMES}
        p["T"] = p["T"] + np.where(speech, rng.normal(0.0, spec.token_jitter_mm, len(labels)),
                                   0.0)
        f = np.asarray(model.evaluate(times, start, stop, p, truth.variant), float)
        out[ch] = f + spec.rest_mm.get(ch, 0.0) + rng.normal(0.0, spec.noise_mm, times.size)
    return times, out


def write_utterance(folder: Path, name: str, phones: list[Segment], times: np.ndarray,
                    data: dict[str, np.ndarray]) -> Path:
    """``name.csv`` and ``name.lab`` in ``folder``; returns the CSV's path."""
    cols = list(data)
    table = np.column_stack([times] + [data[c] for c in cols])
    csv = folder / f"{name}.csv"
    np.savetxt(csv, table, delimiter=",", fmt="%.4f",
               header=",".join(["time_s"] + [f"{c}_mm" for c in cols]), comments="")
    lab = "".join(f"{s.start:.3f} {s.end:.3f} {s.label}\n" for s in phones)
    (folder / f"{name}.lab").write_text(lab)
    return csv


@dataclass
class Corpus:
    """A synthetic corpus on disk: the utterances' CSV paths, the truth and the seed."""

    folder: Path
    paths: list[Path]
    truth: Preset
    seed: Preset
    spec: CorpusSpec


def make_corpus(folder: str | Path, seed: Preset, spec: CorpusSpec) -> Corpus:
    """Write ``spec.n_utterances`` synthetic utterances and the truth into ``folder``."""
    folder = Path(folder)
    folder.mkdir(parents=True, exist_ok=True)
    rng = np.random.default_rng(spec.seed)
    truth = truth_preset(seed, spec, rng)
    truth.save(folder / "SYNTHETIC-truth.json")
    paths = []
    for i in range(spec.n_utterances):
        phones = utterance(rng, spec)
        times, data = trajectories(truth, phones, spec, rng)
        paths.append(write_utterance(folder, f"SYNTHETIC-{i + 1:03d}", phones, times, data))
    (folder / "README.txt").write_text(
        "SYNTHETIC data, not speech: made by bench/synthetic_corpus.py from a known truth\n"
        f"(SYNTHETIC-truth.json) with per-token target jitter ({spec.token_jitter_mm} mm) and "
        f"sensor noise ({spec.noise_mm} mm).\n")
    return Corpus(folder, paths, truth, seed, spec)
