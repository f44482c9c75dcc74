"""Recordings as a session knows them: where they are, how they were read, their role."""

from __future__ import annotations

import json
import math
from collections.abc import Iterable, Mapping
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import numpy as np

from .bounds import finite_number
from .label_edits import tiers_from_json
from .recording import Recording, Segment, check_speech_rate

#: a recording's role in a session: fitted by the refinement, or only judging it
FIT, VALIDATE = "fit", "validate"
ROLES = (FIT, VALIDATE)

# -- recordings -----------------------------------------------------------------------------

#: the longest recording or labels path a session may store (characters)
_MAX_PATH = 4096


@dataclass
class RecordingRef:
    """A recording as the session knows it: where it is, what it was, how it was read.

    ``path`` (and ``labels``) are relative to the session file's folder once the session has
    been saved, where they can be (absolute before, and for a file on another drive or with
    nothing but the root in common: :func:`core.session_paths.stored_path`).
    ``mapping``: the loader's channel mapping as JSON (None = the loader's default for the
    format); ``rest_override``: rest values (mm) set by the user.
    ``id``: the recording's name in this session, unique and stable (results and history
    are keyed by it; the file name unless two recordings share one). ``role``: ``"fit"``
    (the refinement fits it) or ``"validate"`` (it only judges the fit). ``fit_span``:
    ``(start_s, end_s)`` of a fit recording's part used for fitting; the rest of it
    validates (None = all of it is fitted). ``phones``: a phone sequence synthesised in the
    session (format ``"phones"``), held inline with no file: ``path`` is then only its name,
    and the recording has no data (see :func:`core.timings.phones_recording`).
    ``rate_override``: the recording's speech rate (phones/s) set by the user, which the
    model takes instead of the rate of its labels (None = from the labels). ``speaker``: who
    speaks (None = the recording is a speaker of its own, named by its id): the recordings of
    one speaker share a rest value, an offset in speaker-adaptive fitting, and a profile in the
    preset (:mod:`core.speakers`). ``edited_labels``: the recording's phones and words as
    edited in the session (:meth:`core.label_edits.Tiers.to_json`), which replace those of
    its label file when it is loaded (None = the file's, unedited); the label file itself is
    never written.
    """

    path: str
    sha256: str | None = None
    format: str | None = None
    mapping: dict[str, Any] | None = None
    rest_override: dict[str, float] = field(default_factory=dict)
    labels: str | None = None
    id: str = ""
    role: str = FIT
    fit_span: tuple[float, float] | None = None
    phones: list[Segment] | None = None
    rate_override: float | None = None
    speaker: str | None = None
    edited_labels: dict[str, Any] | None = None

    @property
    def name(self) -> str:
        return Path(self.path).name

    @property
    def speaker_name(self) -> str:
        """The speaker's name: :attr:`speaker`, else the recording's own id."""
        return self.speaker or self.id

    def to_json(self) -> dict[str, Any]:
        out = {"id": self.id, "path": self.path, "sha256": self.sha256, "format": self.format,
               "mapping": self.mapping, "rest_override": dict(self.rest_override),
               "labels": self.labels, "role": self.role,
               "fit_span": None if self.fit_span is None else list(self.fit_span)}
        if self.phones is not None:
            out["phones"] = [[s.label, s.start, s.end] for s in self.phones]
        if self.rate_override is not None:  # optional: absent = from the labels
            out["rate_override"] = self.rate_override
        if self.speaker is not None:  # optional: absent = a speaker of its own
            out["speaker"] = self.speaker
        if self.edited_labels is not None:  # optional: absent = the label file's
            out["edited_labels"] = json.loads(json.dumps(self.edited_labels))
        return out

    @classmethod
    def from_json(cls, data: Any, where: str = "recording") -> RecordingRef:
        if not isinstance(data, Mapping):
            raise ValueError(f"{where} must be an object")
        path = data.get("path")
        if not isinstance(path, str) or not path:
            raise ValueError(f"{where}.path must be a non-empty string")
        for k in ("sha256", "format", "labels"):
            if data.get(k) is not None and not isinstance(data.get(k), str):
                raise ValueError(f"{where}.{k} must be a string or null")
        for k in ("path", "labels"):
            v = data.get(k)
            if isinstance(v, str) and ("\x00" in v or len(v) > _MAX_PATH):
                raise ValueError(f"{where}.{k} is not a usable path (a NUL character, or "
                                 f"longer than {_MAX_PATH} characters)")
        mapping = data.get("mapping")
        if mapping is not None and not isinstance(mapping, Mapping):
            raise ValueError(f"{where}.mapping must be an object or null")
        rest = data.get("rest_override") or {}
        if not isinstance(rest, Mapping):
            raise ValueError(f"{where}.rest_override must map channels to mm")
        rid = data.get("id", "")
        if not isinstance(rid, str):
            raise ValueError(f"{where}.id must be a string")
        role = data.get("role", FIT)
        if role not in ROLES:
            raise ValueError(f"{where}.role is {role!r}, expected one of {', '.join(ROLES)}")
        span = data.get("fit_span")
        if span is not None:
            if not isinstance(span, list) or len(span) != 2:
                raise ValueError(f"{where}.fit_span must be [start_s, end_s] or null")
            span = (finite_number(span[0], f"{where}.fit_span[0]"),
                    finite_number(span[1], f"{where}.fit_span[1]"))
            if not span[1] > span[0]:
                raise ValueError(f"{where}.fit_span: the end {span[1]:g} s is not after the "
                                 f"start {span[0]:g} s")
        phones = data.get("phones")
        if phones is not None:
            phones = _phones_json(phones, f"{where}.phones")
        speaker = data.get("speaker")
        if speaker is not None and (not isinstance(speaker, str) or not speaker.strip()
                                    or len(speaker) > 200):
            raise ValueError(f"{where}.speaker must be a name (a non-empty string) or null")
        edited = data.get("edited_labels")
        if edited is not None:  # checked against the signal when the recording is loaded
            edited = tiers_from_json(edited, -math.inf, math.inf,
                                     f"{where}.edited_labels").to_json()
        rate = data.get("rate_override")
        if rate is not None:
            try:
                rate = check_speech_rate(rate)
            except ValueError as exc:
                raise ValueError(f"{where}.rate_override: {exc}") from None
        return cls(
            path=path, sha256=data.get("sha256"), format=data.get("format"),
            mapping=None if mapping is None else json.loads(json.dumps(mapping)),
            rest_override={str(k): finite_number(v, f"{where}.rest_override.{k}")
                           for k, v in rest.items()},
            labels=data.get("labels"), id=rid, role=role, fit_span=span, phones=phones,
            rate_override=rate, speaker=None if speaker is None else speaker.strip(),
            edited_labels=edited,
        )


def _phones_json(data: Any, where: str) -> list[Segment]:
    """Inline phones ``[[label, start_s, end_s], ...]``, in time order and not overlapping."""
    if not isinstance(data, list) or not data:
        raise ValueError(f"{where} must be a non-empty list of [label, start_s, end_s]")
    out: list[Segment] = []
    for i, item in enumerate(data):
        if (not isinstance(item, list) or len(item) != 3 or not isinstance(item[0], str)):
            raise ValueError(f"{where}[{i}] must be [label, start_s, end_s]")
        a = finite_number(item[1], f"{where}[{i}][1]")
        b = finite_number(item[2], f"{where}[{i}][2]")
        if not b > a or (out and a < out[-1].end - 1e-9):
            raise ValueError(f"{where}[{i}]: {a:g}-{b:g} s is empty, backwards or overlaps "
                             "the phone before")
        out.append(Segment(item[0], a, b))
    return out





def unique_name(name: str, taken: Iterable[str]) -> str:
    """``name``, or ``name-2``, ``name-3``... if it is taken."""
    taken = set(taken)
    out, k = name, 2
    while out in taken:
        out, k = f"{name}-{k}", k + 1
    return out



HELD_OUT = "{} (held out)"


def takes_part(rec: Recording) -> bool:
    """Whether a recording can be fitted or judge a fit: it has phone labels (the model has
    something to place) and recorded data (a recording synthesised from phones has none)."""
    return bool(rec.phones) and any(np.isfinite(np.asarray(v, float)).any()
                                    for v in rec.channels.values())


def fit_and_validation(pairs: Iterable[tuple[RecordingRef, Recording]]
                       ) -> tuple[list[tuple[str, Recording]], list[tuple[str, Recording]]]:
    """The named recordings a refinement fits, and those that judge it.

    A ``fit`` recording is fitted whole, or, with a ``fit_span``, on the frames inside the
    span while the frames outside validate (as ``"<id> (held out)"``); a ``validate``
    recording only validates; recordings without phone labels or without data (synthesised
    from phones) are in neither (:func:`takes_part`). Each part
    keeps all of the recording's labels and its rest
    values (the other part's frames are missing data)."""
    fit: list[tuple[str, Recording]] = []
    val: list[tuple[str, Recording]] = []
    for ref, rec in pairs:
        if not takes_part(rec):
            continue  # nothing to fit, nothing to judge
        if ref.role == VALIDATE:
            val.append((ref.id, rec))
        elif ref.fit_span is None:
            fit.append((ref.id, rec))
        else:
            t = rec.times
            inside = (t >= ref.fit_span[0]) & (t < ref.fit_span[1])
            fit.append((ref.id, rec.masked(inside)))
            if not inside.all():
                val.append((HELD_OUT.format(ref.id), rec.masked(~inside)))
    return fit, val


