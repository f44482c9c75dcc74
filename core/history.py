"""The refinement history of a session: what each refinement started from and proposed."""

from __future__ import annotations

import datetime as _dt
import json
from collections.abc import Mapping
from dataclasses import dataclass, field
from typing import Any

from .preset import Preset

# -- history ----------------------------------------------------------------------------------

@dataclass
class HistoryEntry:
    """One refinement: what it started from, what it proposed, and whether it was accepted.

    ``seed`` / ``proposal``: preset JSON objects. ``before`` / ``after``:
    ``{recording id: {channel: {"rmse_mm", "mae_mm", "n", ...}}}`` on the fitted frames,
    ``validation_before`` / ``validation_after`` the same on the validation frames.
    ``accepted``: True (the proposal became the session's values), False (rejected), None
    (not decided yet). ``selection``: the table of a model selection (empty for a plain
    refinement). ``kept_seed``: channels the validation guard kept at the seed, with their
    validation RMSE ``[seed, fit]``. ``statistics``: per channel what the fit assumed and
    found (:func:`core.refine.result.channel_statistics`: the noise sd, the prior's strength,
    the tokens per phoneme, the cross-validated error).
    """

    id: str
    time: str
    channels: list[str]
    options: dict[str, Any]
    seed: dict[str, Any]
    proposal: dict[str, Any]
    before: dict[str, dict[str, dict[str, Any]]] = field(default_factory=dict)
    after: dict[str, dict[str, dict[str, Any]]] = field(default_factory=dict)
    accepted: bool | None = None
    status: str = ""
    message: str = ""
    random_seed: int = 0
    validation_before: dict[str, dict[str, dict[str, Any]]] = field(default_factory=dict)
    validation_after: dict[str, dict[str, dict[str, Any]]] = field(default_factory=dict)
    selection: dict[str, Any] = field(default_factory=dict)
    kept_seed: dict[str, list[float]] = field(default_factory=dict)
    statistics: dict[str, dict[str, Any]] = field(default_factory=dict)

    def seed_preset(self) -> Preset:
        return Preset.from_json(self.seed)

    def proposal_preset(self) -> Preset:
        return Preset.from_json(self.proposal)

    def to_json(self) -> dict[str, Any]:
        return {
            "id": self.id, "time": self.time, "channels": list(self.channels),
            "options": json.loads(json.dumps(self.options)),
            "seed": self.seed, "proposal": self.proposal,
            "before": self.before, "after": self.after, "accepted": self.accepted,
            "status": self.status, "message": self.message, "random_seed": self.random_seed,
            "validation_before": self.validation_before,
            "validation_after": self.validation_after, "selection": self.selection,
            "kept_seed": self.kept_seed, "statistics": self.statistics,
        }

    @classmethod
    def from_json(cls, data: Any, where: str = "history entry") -> HistoryEntry:
        if not isinstance(data, Mapping):
            raise ValueError(f"{where} must be an object")
        for k in ("seed", "proposal"):
            try:
                Preset.from_json(data.get(k))
            except ValueError as exc:
                raise ValueError(f"{where}.{k}: {exc}") from None
        acc = data.get("accepted")
        if acc is not None and not isinstance(acc, bool):
            raise ValueError(f"{where}.accepted must be true, false or null")
        chans = data.get("channels", [])
        if not isinstance(chans, list) or not all(isinstance(c, str) for c in chans):
            raise ValueError(f"{where}.channels must be a list of channel names")
        rs = data.get("random_seed", 0)
        if isinstance(rs, bool) or not isinstance(rs, int):
            raise ValueError(f"{where}.random_seed must be an integer")
        for k in ("before", "after", "options", "validation_before", "validation_after",
                  "selection", "kept_seed", "statistics"):
            if not isinstance(data.get(k, {}), Mapping):
                raise ValueError(f"{where}.{k} must be an object")
        return cls(
            id=str(data.get("id", "")), time=str(data.get("time", "")), channels=list(chans),
            options=json.loads(json.dumps(data.get("options", {}))),
            seed=json.loads(json.dumps(data["seed"])),
            proposal=json.loads(json.dumps(data["proposal"])),
            before=json.loads(json.dumps(data.get("before", {}))),
            after=json.loads(json.dumps(data.get("after", {}))),
            accepted=acc, status=str(data.get("status", "")),
            message=str(data.get("message", "")), random_seed=rs,
            validation_before=json.loads(json.dumps(data.get("validation_before", {}))),
            validation_after=json.loads(json.dumps(data.get("validation_after", {}))),
            selection=json.loads(json.dumps(data.get("selection", {}))),
            kept_seed=json.loads(json.dumps(data.get("kept_seed", {}))),
            statistics=json.loads(json.dumps(data.get("statistics", {}))),
        )



def now_iso() -> str:
    """The current time as an ISO 8601 string (UTC, seconds)."""
    return _dt.datetime.now(_dt.UTC).replace(microsecond=0).isoformat()


