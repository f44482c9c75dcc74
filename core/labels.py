"""Label maps: recorded phone labels -> model phonemes (SPEC section 3)."""

from __future__ import annotations

import re
from collections.abc import Iterable, Mapping
from dataclasses import dataclass, field

#: The one class every silence, pause and breath label maps to.
REST = "#"

#: Labels that mean "no speech" in the corpora we read (compared case-insensitively).
REST_LABELS: frozenset[str] = frozenset(
    {"", "sil", "sp", "#", "<p:>", "<p>", "&p:", "breath", "pau", "h#", "spn", "<sil>", "_",
     "silence"}
)

_STRESS = re.compile(r"^([A-Za-z]+)[012]$")


@dataclass
class LabelMap:
    """Maps labels to model phonemes: explicit entries first, then the built-in rules.

    ``groups``: ``{label: phoneme}`` chosen by the user (``{"P": "BMP", "B": "BMP"}``, say).
    ``strip_stress``: drop ARPAbet stress digits (``UW1`` -> ``UW``).
    ``rest_labels``: labels that map to the rest class ``#``.
    """

    groups: dict[str, str] = field(default_factory=dict)
    strip_stress: bool = True
    rest_labels: frozenset[str] = REST_LABELS

    def __call__(self, label: str) -> str:
        raw = label.strip()
        if raw in self.groups:
            return self.groups[raw]
        if raw.lower() in self.rest_labels:
            return REST
        if self.strip_stress:
            m = _STRESS.match(raw)
            if m:
                raw = m.group(1)
        return self.groups.get(raw, raw)

    def map_all(self, labels: Iterable[str]) -> list[str]:
        return [self(lab) for lab in labels]

    def to_json(self) -> dict:
        out: dict = {"groups": dict(self.groups), "strip_stress": self.strip_stress}
        if self.rest_labels != REST_LABELS:
            out["rest_labels"] = sorted(self.rest_labels)
        return out

    @classmethod
    def from_json(cls, data: Mapping | None) -> LabelMap:
        """Read the ``label_map`` object of a preset or session (``None`` = defaults).

        Accepts the full form ``{"groups": {...}, "strip_stress": bool, "rest_labels": [...]}``
        and the short form ``{label: phoneme, ...}``.
        """
        if not data:
            return cls()
        if not isinstance(data, Mapping):
            raise ValueError("label_map must be an object")
        if "groups" in data or "strip_stress" in data or "rest_labels" in data:
            groups = data.get("groups", {}) or {}
            if not isinstance(groups, Mapping) or not all(
                isinstance(k, str) and isinstance(v, str) for k, v in groups.items()
            ):
                raise ValueError("label_map.groups must map label strings to phoneme strings")
            rest = data.get("rest_labels")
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
            )
        if not all(isinstance(k, str) and isinstance(v, str) for k, v in data.items()):
            raise ValueError("label_map must map label strings to phoneme strings")
        return cls(groups=dict(data))
