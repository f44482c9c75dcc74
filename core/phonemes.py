"""The model phoneme inventory, its phonological classes and the symbol tables to it.

The data is ``core/data/phonemes.json``: every model phoneme (ARPAbet-like names, ``#`` for
rest) with its features — consonants: place, manner, voicing; vowels: height, backness,
rounding; diphthongs: the features of their first and second element — and one symbol table
per alphabet (``arpabet``, ``sampa-en``, ``sampa-de``, ``sampa-it``, ``mrpa``, ``ipa``) from
its symbols to model phonemes.

Classes, from the most specific level to the most general (:data:`LEVELS`):

=========  ==========================================  =======================================
level      consonants                                  vowels (diphthongs by first element)
=========  ==========================================  =======================================
0 phoneme  the phoneme itself (``M``)                  the phoneme itself (``UW``)
1 narrow   place and manner (``bilabial nasal``)       height group, backness, rounding
                                                       (``close back rounded vowel``)
2 place    place (``bilabial``)                        backness, rounding
                                                       (``back rounded vowel``)
3 broad    articulator (``labial consonant``)          rounding (``rounded vowel``)
4 kind     ``consonant``                               ``vowel``
=========  ==========================================  =======================================

Height groups: close (close, near-close), mid (close-mid, mid, open-mid), open (near-open,
open). Articulators: labial (bilabial, labiodental, labial-velar), coronal (dental, alveolar,
postalveolar), dorsal (palatal, velar), glottal. The rest phoneme ``#`` is class ``rest`` on
every level above 0. Voicing is a feature but no level: voiced and voiceless partners share
their classes. A name outside the inventory (a user's group such as ``BMP``) has no class.
"""

from __future__ import annotations

import json
from collections.abc import Mapping
from dataclasses import dataclass
from pathlib import Path

INVENTORY_PATH = Path(__file__).resolve().parent / "data" / "phonemes.json"

#: Class levels, most specific first (see the module text); index = level number.
LEVELS: tuple[str, ...] = ("phoneme", "narrow", "place", "broad", "kind")

#: The class of the rest phoneme on every level above 0.
REST_CLASS = "rest"


@dataclass(frozen=True)
class Phoneme:
    """One model phoneme and its features (None where a feature does not apply)."""

    name: str
    kind: str  # "consonant", "vowel", "diphthong" or "rest"
    ipa: str = ""
    place: str | None = None
    manner: str | None = None
    voiced: bool | None = None
    height: str | None = None  # vowels; a diphthong's first element
    backness: str | None = None
    rounded: bool | None = None
    second: tuple[str, str, bool] | None = None  # a diphthong's (height, backness, rounded)


def _read_inventory(path: Path) -> tuple[dict[str, Phoneme], dict[str, dict[str, str]],
                                         dict[str, str], dict[str, str]]:
    data = json.loads(path.read_text(encoding="utf-8"))
    phonemes: dict[str, Phoneme] = {}
    for name, f in data["phonemes"].items():
        first = f.get("first", f)
        second = f.get("second")
        phonemes[name] = Phoneme(
            name=name, kind=f["kind"], ipa=f.get("ipa", ""), place=f.get("place"),
            manner=f.get("manner"), voiced=f.get("voiced"), height=first.get("height"),
            backness=first.get("backness"), rounded=first.get("rounded"),
            second=None if second is None else (second["height"], second["backness"],
                                                bool(second["rounded"])),
        )
    tables = {a: dict(t) for a, t in data["alphabets"].items()}
    for a, t in tables.items():
        unknown = sorted(set(t.values()) - set(phonemes))
        if unknown:
            raise RuntimeError(f"{path}: alphabet {a} maps to unknown phonemes {unknown}")
    return phonemes, tables, dict(data["place_groups"]), dict(data["height_groups"])


PHONEMES: Mapping[str, Phoneme]
SYMBOL_TABLES: Mapping[str, Mapping[str, str]]
PHONEMES, SYMBOL_TABLES, _PLACE_GROUPS, _HEIGHT_GROUPS = _read_inventory(INVENTORY_PATH)

#: Alphabet settings a label map accepts: ``auto`` tries the model names and then every table
#: in :data:`AUTO_ORDER`; ``none`` uses no table (labels are taken as they are).
ALPHABETS: tuple[str, ...] = ("auto", *SYMBOL_TABLES, "none")

#: The order in which ``auto`` tries the tables: the first that knows a symbol wins. ARPAbet
#: comes first, so an upper-case ``S``, ``Z``, ``N``, ``T``, ``D`` or ``Y`` is read as ARPAbet;
#: SAMPA recordings that use them (for ʃ ʒ ŋ θ ð ʏ) need their alphabet set.
AUTO_ORDER: tuple[str, ...] = ("arpabet", "sampa-de", "sampa-it", "sampa-en", "mrpa", "ipa")

_IPA_MARKS = str.maketrans("", "", "ˈˌ\u0361\u035c\u203f")


def to_model(symbol: str, alphabet: str = "auto") -> str | None:
    """The model phoneme a symbol stands for in ``alphabet``, or None if it names none.

    ``auto``: a model phoneme name stands for itself, else the first table of
    :data:`AUTO_ORDER` that knows the symbol. A named alphabet: its table, then the model
    names; ``arpabet`` also reads lower case (TIMIT's ``iy``). ``none``: no table.
    """
    if alphabet == "none":
        return None
    if alphabet == "auto":
        if symbol in PHONEMES:
            return symbol
        for a in AUTO_ORDER:
            hit = _lookup(symbol, a)
            if hit is not None:
                return hit
        return None
    if alphabet not in SYMBOL_TABLES:
        raise ValueError(f"unknown alphabet {alphabet!r} (known: {', '.join(ALPHABETS)})")
    hit = _lookup(symbol, alphabet)
    if hit is None and alphabet == "arpabet":
        hit = _lookup(symbol.upper(), alphabet)
    if hit is None and symbol in PHONEMES:
        return symbol
    return hit


def _lookup(symbol: str, alphabet: str) -> str | None:
    table = SYMBOL_TABLES[alphabet]
    hit = table.get(symbol)
    if hit is None and alphabet == "ipa":  # stress marks and tie bars do not matter
        bare = symbol.translate(_IPA_MARKS)
        hit = table.get(bare) or table.get(bare.replace("ː", ""))
    return hit


def level_index(level: int | str) -> int:
    """A level given by number or name (:data:`LEVELS`) as its number."""
    if isinstance(level, str):
        if level not in LEVELS:
            raise ValueError(f"unknown class level {level!r} (levels: {', '.join(LEVELS)})")
        return LEVELS.index(level)
    if not 0 <= level < len(LEVELS):
        raise ValueError(f"class level must be 0..{len(LEVELS) - 1}, not {level}")
    return int(level)


def phoneme_class(phoneme: str, level: int | str) -> str | None:
    """The class key of ``phoneme`` at ``level`` (see :data:`LEVELS`), None if the phoneme is
    not in the inventory. Level 0 is the phoneme itself."""
    lv = level_index(level)
    p = PHONEMES.get(phoneme)
    if p is None:
        return None
    if lv == 0:
        return phoneme
    if p.kind == "rest":
        return REST_CLASS
    if p.kind == "consonant":
        return (f"{p.place} {p.manner}", str(p.place), f"{_PLACE_GROUPS[p.place]} consonant",
                "consonant")[lv - 1]
    rounding = "rounded" if p.rounded else "unrounded"
    return (f"{_HEIGHT_GROUPS[p.height]} {p.backness} {rounding} vowel",
            f"{p.backness} {rounding} vowel", f"{rounding} vowel", "vowel")[lv - 1]


def tie_key(phoneme: str, level: int | str) -> str:
    """The key under which a fit ties ``phoneme``'s parameters at ``level``: its class there,
    or the phoneme itself when it has none (a name outside the inventory, or level 0). Two
    phonemes with one key share one set of values."""
    return phoneme_class(phoneme, level) or phoneme


def class_chain(phoneme: str) -> tuple[str, ...]:
    """The classes of ``phoneme`` from level 1 up to the most general (empty if unknown)."""
    if phoneme not in PHONEMES:
        return ()
    keys = (phoneme_class(phoneme, lv) for lv in range(1, len(LEVELS)))
    return tuple(k for k in keys if k is not None)


def _members() -> dict[str, tuple[str, ...]]:
    out: dict[str, list[str]] = {}
    for name in PHONEMES:
        for key in class_chain(name):
            out.setdefault(key, []).append(name)
    return {k: tuple(v) for k, v in out.items()}


_MEMBERS = _members()


def class_members(key: str) -> tuple[str, ...]:
    """The inventory phonemes of a class key (in inventory order; empty if no such class)."""
    return _MEMBERS.get(key, ())


def class_keys(level: int | str) -> list[str]:
    """Every class key of one level, in inventory order."""
    lv = level_index(level)
    seen: dict[str, None] = {}
    for name in PHONEMES:
        seen.setdefault(phoneme_class(name, lv) or name, None)
    return list(seen)


def describe(phoneme: str) -> str:
    """The phoneme's narrow class as words (``bilabial nasal``), or '' if not in the inventory."""
    return phoneme_class(phoneme, 1) or ""


__all__ = [
    "ALPHABETS", "AUTO_ORDER", "INVENTORY_PATH", "LEVELS", "PHONEMES", "REST_CLASS",
    "SYMBOL_TABLES", "Phoneme", "class_chain", "class_keys", "class_members", "describe",
    "level_index", "phoneme_class", "tie_key", "to_model",
]
