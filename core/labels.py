"""Label maps: recorded phone labels -> model phonemes (SPEC section 3)."""

from __future__ import annotations

import re
from collections.abc import Iterable, Mapping
from dataclasses import dataclass, field

from .phonemes import ALPHABETS, AUTO_ORDER, to_model

#: The one class every silence, pause and breath label maps to.
REST = "#"

#: Labels that mean "no speech" in the corpora we read (compared case-insensitively).
REST_LABELS: frozenset[str] = frozenset(
    {"", "sil", "sp", "#", "<p:>", "<p>", "&p:", "breath", "pau", "h#", "spn", "<sil>", "_",
     "silence"}
)

_STRESS = re.compile(r"^([A-Za-z]+)[012]$")


#: The alphabet setting of a label map that does not name one.
DEFAULT_ALPHABET = "auto"


@dataclass
class LabelMap:
    """Maps labels to model phonemes, in this order: the explicit ``groups``, the rest labels,
    ARPAbet stress stripping (then ``groups`` again), the symbol table of ``alphabet``
    (:func:`core.phonemes.to_model`); a label none of them knows stays as it is.

    ``groups``: ``{label: phoneme}`` chosen by the user (``{"P": "BMP", "B": "BMP"}``, say).
    ``strip_stress``: drop ARPAbet stress digits (``UW1`` -> ``UW``).
    ``rest_labels``: labels that map to the rest class ``#``.
    ``alphabet``: ``auto`` (model names, then every table), one of ``arpabet``,
    ``sampa-en``, ``sampa-de``, ``sampa-it``, ``mrpa``, ``ipa``, or ``none`` (no table).
    """

    groups: dict[str, str] = field(default_factory=dict)
    strip_stress: bool = True
    rest_labels: frozenset[str] = REST_LABELS
    alphabet: str = DEFAULT_ALPHABET

    def __post_init__(self) -> None:
        if self.alphabet not in ALPHABETS:
            raise ValueError(f"alphabet is {self.alphabet!r}, expected one of "
                             f"{', '.join(ALPHABETS)}")

    def __call__(self, label: str) -> str:
        return self._map(label)[0]

    def known(self, label: str) -> bool:
        """Whether a rule maps ``label`` (a group, a rest label or a symbol table), as opposed
        to keeping it unchanged because nothing knows it."""
        return self._map(label)[1]

    def unknown(self, labels: Iterable[str]) -> list[str]:
        """The distinct labels of ``labels`` that no rule knows, in order of appearance."""
        seen: dict[str, None] = {}
        for lab in labels:
            if lab not in seen and not self.known(lab):
                seen[lab] = None
        return list(seen)

    def _map(self, label: str) -> tuple[str, bool]:
        fixed, raw = self._before_tables(label)
        if fixed is not None:
            return fixed, True
        model = to_model(raw, self.alphabet)
        return (raw, False) if model is None else (model, True)

    def _before_tables(self, label: str) -> tuple[str | None, str]:
        """The phoneme the groups or the rest labels give (else None), and the label with its
        stress digit stripped, as the symbol tables see it."""
        raw = label.strip()
        if raw in self.groups:
            return self.groups[raw], raw
        if raw.lower() in self.rest_labels:
            return REST, raw
        if self.strip_stress:
            m = _STRESS.match(raw)
            if m:
                raw = m.group(1)
        return self.groups.get(raw), raw

    def misread(self, labels: Iterable[str]) -> tuple[str | None, list[str]]:
        """Under ``auto``: the first alphabet of :data:`core.phonemes.AUTO_ORDER` that knows
        every label the groups and rest labels leave to the tables, and the labels that
        alphabet reads differently from ``auto`` (``("mrpa", ["i"])`` for MOCHA's labels,
        whose ``i`` is the lax vowel). ``(None, [])`` for another alphabet, or when no single
        alphabet knows them all."""
        if self.alphabet != "auto":
            return None, []
        symbols: dict[str, None] = {}
        for lab in labels:
            fixed, raw = self._before_tables(lab)
            if fixed is None:
                symbols.setdefault(raw, None)
        if not symbols:
            return None, []
        for alphabet in AUTO_ORDER:
            reads = {s: to_model(s, alphabet) for s in symbols}
            if all(v is not None for v in reads.values()):
                return alphabet, [s for s, v in reads.items() if v != to_model(s, "auto")]
        return None, []

    def map_all(self, labels: Iterable[str]) -> list[str]:
        return [self(lab) for lab in labels]

    def to_json(self) -> dict:
        out: dict = {"groups": dict(self.groups), "strip_stress": self.strip_stress}
        if self.rest_labels != REST_LABELS:
            out["rest_labels"] = sorted(self.rest_labels)
        if self.alphabet != DEFAULT_ALPHABET:
            out["alphabet"] = self.alphabet
        return out

    @classmethod
    def from_json(cls, data: Mapping | None) -> LabelMap:
        """Read the ``label_map`` object of a preset or session (``None`` = defaults).

        Accepts the full form ``{"groups": {...}, "strip_stress": bool, "rest_labels": [...],
        "alphabet": "auto"}`` (every key optional; no ``alphabet`` = ``auto``) and the short
        form ``{label: phoneme, ...}``.
        """
        if not data:
            return cls()
        if not isinstance(data, Mapping):
            raise ValueError("label_map must be an object")
        if any(k in data for k in ("groups", "strip_stress", "rest_labels", "alphabet")):
            groups = data.get("groups", {}) or {}
            if not isinstance(groups, Mapping) or not all(
                isinstance(k, str) and isinstance(v, str) for k, v in groups.items()
            ):
                raise ValueError("label_map.groups must map label strings to phoneme strings")
            rest = data.get("rest_labels")
            alphabet = data.get("alphabet", DEFAULT_ALPHABET)
            if alphabet not in ALPHABETS:
                raise ValueError(f"alphabet is {alphabet!r}, expected one of "
                                 f"{', '.join(ALPHABETS)}")
            if rest is not None and (not isinstance(rest, list | tuple) or not all(
                    isinstance(s, str) for s in rest)):
                raise ValueError("label_map.rest_labels must be a list of label strings")
            strip = data.get("strip_stress", True)
            if not isinstance(strip, bool):
                raise ValueError("label_map.strip_stress must be true or false")
            return cls(
                groups=dict(groups),
                strip_stress=strip,
                rest_labels=frozenset(s.lower() for s in rest) if rest else REST_LABELS,
                alphabet=alphabet,
            )
        if not all(isinstance(k, str) and isinstance(v, str) for k, v in data.items()):
            raise ValueError("label_map must map label strings to phoneme strings")
        return cls(groups=dict(data))
