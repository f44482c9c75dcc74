"""Sessions: the recordings, the preset being tuned, its bounds and the refinement history.

A session is plain data (no Qt, no jax) and one JSON file (SPEC section 4; the layout is in
docs/formats.md): the recordings (:mod:`core.recording_refs`), the preset, the bounds
(:mod:`core.bounds`), the refinement options (:class:`core.options.RefineOptions`) and the
history (:mod:`core.history`), with a schema version (:mod:`core.schema`).

Recording paths are relative to the session file's folder where they can be, absolute
otherwise (:mod:`core.session_paths`); saving to another folder rewrites them. ``bounds``
lists only explicit entries; ``"*"`` as phoneme or channel makes an entry apply to all (see
:meth:`Session.bound`). Files of an older ``schema_version`` are migrated on load (the
chain in :data:`MIGRATIONS`); a newer one is refused with a message. Saving is atomic
(temporary file, fsync, rename), so a crash mid-save leaves the previous file intact.
"""

from __future__ import annotations

import dataclasses
import json
import os
from collections.abc import Iterable, Mapping
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

from .bounds import (
    DEFAULT_FREE,
    DEFAULT_TRUST,
    WILDCARD,
    BoundKey,
    ParamBound,
    bounds_from_json,
    bounds_to_json,
    check_bound,
    default_bound,
    default_trust,
)
from .conditioning import LowPass, conditioned
from .errors import FormatError, Progress, UserError, read_or_why, shown, stop_if_asked
from .files import check_regular, os_reason
from .history import HistoryEntry, now_iso
from .jsonio import read_json_file, write_json_atomic
from .label_edits import with_edited_labels
from .labels import LabelMap
from .loaders import load_recording
from .mapping import ChannelMapping
from .options import RefineOptions
from .params import CHANNELS, PARAM_SPECS, VARIANTS
from .preset import Preset
from .recording import Recording, Segment, file_checksum
from .recording_refs import (
    FIT,
    HELD_OUT,
    ROLES,
    VALIDATE,
    RecordingRef,
    fit_and_validation,
    unique_name,
)
from .schema import MIGRATIONS, SCHEMA_VERSION, migrate
from .session_paths import resolve_stored, stored_path
from .speakers import with_speaker_rest
from .timings import PHONES_FORMAT, phones_recording

FORMAT = "coartic-session"

_KNOWN_KEYS = {"format", "schema_version", "model", "label_map", "recordings", "preset",
               "bounds", "fit_channels", "settings", "history", "extras", "lowpass"}


@dataclass
class Session:
    """Everything a tuning session holds (plain data; the GUI and the command line share it).

    ``bounds``: explicit per-parameter settings keyed by (phoneme, channel, param); use
    :meth:`bound` to read them (it falls back to :func:`default_bound`). ``settings``: the
    refinement options (their ``channels`` are the channels to fit, :attr:`fit_channels`,
    written as ``fit_channels`` in the file). ``extras``: anything a front end
    wants to keep in the file (kept as is). ``lowpass``: the zero-phase low-pass the
    recordings' data go through (:mod:`core.conditioning`; None = raw). ``path``: where
    the session was loaded from or last saved (not part of the data).
    """

    preset: Preset = field(default_factory=Preset)
    recordings: list[RecordingRef] = field(default_factory=list)
    bounds: dict[BoundKey, ParamBound] = field(default_factory=dict)
    settings: RefineOptions = field(default_factory=RefineOptions)
    history: list[HistoryEntry] = field(default_factory=list)
    extras: dict[str, Any] = field(default_factory=dict)
    lowpass: LowPass | None = None
    path: Path | None = field(default=None, compare=False)

    def __post_init__(self) -> None:
        refs, self.recordings = self.recordings, []
        for ref in refs:  # every recording gets an id of its own
            self.add(ref)

    @property
    def fit_channels(self) -> list[str]:
        """The channels a refinement fits (``settings.channels``)."""
        return self.settings.channels

    @fit_channels.setter
    def fit_channels(self, channels: Iterable[str]) -> None:
        self.settings.channels = list(channels)

    @classmethod
    def new(cls, preset: Preset | None = None) -> Session:
        return cls(preset=Preset() if preset is None else preset)

    # -- model / labels ---------------------------------------------------------------------
    @property
    def label_map(self) -> LabelMap:
        return self.preset.label_map

    @label_map.setter
    def label_map(self, value: LabelMap) -> None:
        self.preset.label_map = value

    @property
    def variant(self) -> str:
        return self.preset.variant

    @variant.setter
    def variant(self, value: str) -> None:
        if value not in VARIANTS:
            raise ValueError(f"unknown model variant {value!r}")
        self.preset.variant = value

    # -- bounds -----------------------------------------------------------------------------
    def bound(self, phoneme: str, channel: str, name: str) -> ParamBound:
        """The bounds, free flag and trust of one parameter.

        Looked up as (phoneme, channel, name), then the wildcards (phoneme, "*", name),
        ("*", channel, name), ("*", "*", name), then :func:`default_bound`.
        """
        for key in ((phoneme, channel, name), (phoneme, WILDCARD, name),
                    (WILDCARD, channel, name), (WILDCARD, WILDCARD, name)):
            b = self.bounds.get(key)
            if b is not None:
                return b
        return default_bound(phoneme, channel, name)

    def set_bound(self, phoneme: str, channel: str, name: str, bound: ParamBound) -> None:
        """Set one parameter's bound (an explicit entry, unless it names a phoneme and a
        channel and equals what the wildcards and defaults already give). An entry with a
        wildcard is always kept: the lookups it serves see other entries and per-phoneme
        defaults that its own lookup does not (a phoneme's entry for every channel overrides
        the channels' own, ``("*", channel, name)``; the rest target's default differs from
        other phonemes')."""
        if name not in PARAM_SPECS:
            raise KeyError(f"unknown parameter {name!r}")
        check_bound(name, bound, f"the bound of {name} of {phoneme} on {channel}")
        key = (phoneme, channel, name)
        self.bounds.pop(key, None)
        named = WILDCARD not in (phoneme, channel)
        if not named or bound != self.bound(phoneme, channel, name):
            self.bounds[key] = bound

    def set_free(self, names: Iterable[str], free: bool = True,
                 phonemes: Iterable[str] | None = None,
                 channels: Iterable[str] | None = None) -> None:
        """Mark parameters free or fixed for many phonemes/channels at once."""
        phs = list(self.preset.phonemes) if phonemes is None else list(phonemes)
        chs = list(CHANNELS) if channels is None else list(channels)
        for ph in phs:
            for ch in chs:
                for n in names:
                    b = self.bound(ph, ch, n)
                    self.set_bound(ph, ch, n, ParamBound(b.lower, b.upper, free, b.trust))

    # -- recordings -------------------------------------------------------------------------
    @property
    def folder(self) -> Path:
        return Path.cwd() if self.path is None else Path(self.path).resolve().parent

    def resolve(self, ref: RecordingRef | str) -> Path:
        """The absolute path of a recording (or of any path stored in the session), relative
        to the session's folder (:func:`core.session_paths.resolve_stored`)."""
        return resolve_stored(ref.path if isinstance(ref, RecordingRef) else ref, self.folder)

    def stored(self, path: str | Path) -> str:
        """How this session stores the path of a file (absolute ``path``): relative to its
        folder where that works once it has a file (:func:`core.session_paths.stored_path`),
        absolute before."""
        p = Path(path)
        return stored_path(p, self.folder) if self.path else p.as_posix()

    def open_recording(self, path: str | Path, *, format: str | None = None,
                       mapping: ChannelMapping | None = None,
                       labels: str | Path | None = None) -> tuple[RecordingRef, Recording]:
        """Read a recording file as this session would hold it: its reference (with an id
        not yet taken, role ``fit``) and the :class:`Recording`. Nothing is added: pass the
        reference to :meth:`add`. Raises :class:`UserError` when the file cannot be read."""
        path = Path(path).resolve()
        rec = load_recording(path, format=format, mapping=mapping,
                             labels=None if labels is None else Path(labels),
                             label_map=self.label_map)
        ref = RecordingRef(
            path=self.stored(path), sha256=file_checksum(path), format=rec.format,
            mapping=rec.mapping.to_json(),
            labels=None if labels is None else self.stored(Path(labels).resolve()),
            id=unique_name(path.name, (r.id for r in self.recordings)),
        )
        return ref, rec

    def add(self, ref: RecordingRef, index: int | None = None) -> RecordingRef:
        """Put a reference into the session (at ``index``, else last); an id already taken
        gets a suffix."""
        if not ref.id or any(r.id == ref.id for r in self.recordings):
            ref.id = unique_name(ref.id or ref.name, (r.id for r in self.recordings))
        self.recordings.insert(len(self.recordings) if index is None else index, ref)
        return ref

    def add_recording(self, path: str | Path, *, format: str | None = None,
                      mapping: ChannelMapping | None = None,
                      labels: str | Path | None = None) -> Recording:
        """Read a recording file, add its reference, and return the :class:`Recording`."""
        ref, rec = self.open_recording(path, format=format, mapping=mapping, labels=labels)
        self.add(ref)
        return rec

    def open_phones(self, phones: list[Segment], name: str) -> tuple[RecordingRef, Recording]:
        """A phone sequence as this session would hold it (inline, see
        :attr:`RecordingRef.phones`): its reference (an id not yet taken) and the recording
        without data. Nothing is added: pass the reference to :meth:`add`."""
        rec = phones_recording(phones, name)
        ref = RecordingRef(path=name, format=PHONES_FORMAT, phones=list(phones),
                           id=unique_name(name, (r.id for r in self.recordings)))
        return ref, rec

    def load_recording(self, ref: RecordingRef, *, accept_changed: bool = False) -> Any:
        """Load one referenced recording; UserError says what is wrong (missing, changed,
        unreadable), naming the file."""
        if ref.phones is not None:
            rec = phones_recording(ref.phones, ref.path).with_rate(ref.rate_override)
            return with_edited_labels(rec, ref)
        path = self.resolve(ref.path)
        labels = None if not ref.labels else self.resolve(ref.labels)
        if not os.path.lexists(path):
            raise UserError(f"recording not found (moved or deleted?); the session expects it "
                            f"at {shown(path)}", ref.path)
        check_regular(path, "recording")  # a FIFO or a device would block or never end
        if ref.sha256 and not accept_changed:
            try:
                digest = file_checksum(path)
            except OSError as exc:
                raise UserError(f"cannot read the recording ({os_reason(exc)})",
                                ref.path) from None
            if digest != ref.sha256:
                raise UserError("the recording changed since it was added to the session "
                                "(checksum differs); add it again to use it", ref.path)
        if labels is not None:
            if not os.path.lexists(labels):
                raise UserError(f"labels file not found: {shown(labels)}", ref.path)
            check_regular(labels, "labels file")
        try:
            mapping = None if ref.mapping is None else ChannelMapping.from_json(ref.mapping)
        except ValueError as exc:
            raise UserError(f"the session's channel mapping is not valid ({exc})",
                            ref.path) from None
        rec = load_recording(path, format=ref.format, mapping=mapping, labels=labels,
                             label_map=self.label_map)
        if ref.rest_override:
            rec = rec.with_rest(dict(ref.rest_override))
        if ref.rate_override is not None:
            rec = rec.with_rate(ref.rate_override)
        return with_edited_labels(rec, ref)

    def load_all(self, *, accept_changed: bool = False, progress: Progress | None = None
                 ) -> tuple[list[tuple[RecordingRef, Recording]], list[str]]:
        """Every recording that loads, with its reference, and one message per recording
        that does not (missing, changed, unreadable). Never raises for one bad recording. The
        session's :attr:`lowpass` is applied (a recording it cannot apply to stays raw, with
        a message). The
        recordings of a speaker who has several share the speaker's rest
        (:func:`core.speakers.with_speaker_rest`). ``progress(done, total)`` before each
        recording and at the end; True from it stops the load (:class:`Cancelled`)."""
        pairs: list[tuple[RecordingRef, Recording]] = []
        problems: list[str] = []
        for k, ref in enumerate(self.recordings):
            stop_if_asked(progress, k, len(self.recordings))
            rec, why = read_or_why(
                lambda ref=ref: self.load_recording(ref, accept_changed=accept_changed),
                ref.path)
            if rec is None:
                problems.append(why)
                continue
            rec, why = conditioned(rec, self.lowpass)  # raw where it cannot be filtered
            if why:
                problems.append(f"{ref.path}: {why}")
            pairs.append((ref, rec))
        if progress is not None:
            progress(len(self.recordings), len(self.recordings))
        return with_speaker_rest(pairs), problems

    def load_recordings(self, *, accept_changed: bool = False
                        ) -> tuple[list[Recording], list[str]]:
        """The recordings that load (without their references; see :meth:`load_all`)."""
        pairs, problems = self.load_all(accept_changed=accept_changed)
        return [rec for _, rec in pairs], problems

    # -- history ----------------------------------------------------------------------------
    def record(self, entry: HistoryEntry) -> HistoryEntry:
        """Append a refinement to the history (with a fresh id if it has none)."""
        if not entry.id or any(e.id == entry.id for e in self.history):
            entry.id = f"r{len(self.history) + 1}"
            while any(e.id == entry.id for e in self.history):
                entry.id += "_"
        self.history.append(entry)
        return entry

    def entry(self, entry_id: str) -> HistoryEntry:
        for e in self.history:
            if e.id == entry_id:
                return e
        raise KeyError(f"no refinement {entry_id!r} in the history")

    def accept(self, entry: HistoryEntry) -> HistoryEntry:
        """Make a refinement's proposal the session's values and mark it accepted (adding
        it to the history if it is not there yet). The one way a proposal is accepted."""
        if entry not in self.history:
            self.record(entry)
        self.preset = entry.proposal_preset()
        entry.accepted = True
        return entry

    def reject(self, entry: HistoryEntry) -> HistoryEntry:
        """Keep the session's values and mark the refinement rejected (adding it to the
        history if it is not there yet)."""
        if entry not in self.history:
            self.record(entry)
        entry.accepted = False
        return entry

    # -- JSON -------------------------------------------------------------------------------
    def to_json(self) -> dict[str, Any]:
        """The session as a JSON object (recording paths as stored)."""
        out: dict[str, Any] = {
            "format": FORMAT,
            "schema_version": SCHEMA_VERSION,
            "model": {"variant": self.preset.variant},
            "label_map": self.preset.label_map.to_json(),
            "recordings": [r.to_json() for r in self.recordings],
            "preset": self.preset.to_json(),
            "bounds": bounds_to_json(self.bounds),
            "fit_channels": list(self.fit_channels),
            "settings": {k: v for k, v in self.settings.to_json().items() if k != "channels"},
            "history": [h.to_json() for h in self.history],
        }
        if self.lowpass is not None:
            out["lowpass"] = self.lowpass.to_json()
        if self.extras:
            out["extras"] = json.loads(json.dumps(self.extras))
        return out

    @classmethod
    def from_json(cls, data: Any, path: str | Path | None = None) -> Session:
        """Validate and read a session object (any supported schema version); ValueError
        names the field that is wrong."""
        if not isinstance(data, Mapping):
            raise ValueError("the session must be a JSON object")
        if data.get("format") != FORMAT:
            raise ValueError(f"format is {data.get('format')!r}, expected {FORMAT!r}")
        data = migrate(dict(data))
        try:
            preset = Preset.from_json(data.get("preset", {}))
        except ValueError as exc:
            raise ValueError(f"preset: {exc}") from None
        model = data.get("model", {}) or {}
        if not isinstance(model, Mapping):
            raise ValueError("model must be an object")
        variant = model.get("variant", preset.variant)
        if variant not in VARIANTS:
            raise ValueError(f"model.variant is {variant!r}, expected one of {list(VARIANTS)}")
        preset.variant = variant
        if "label_map" in data:
            try:
                preset.label_map = LabelMap.from_json(data["label_map"])
            except ValueError as exc:
                raise ValueError(f"label_map: {exc}") from None
        recs = data.get("recordings", [])
        if not isinstance(recs, list):
            raise ValueError("recordings must be a list")
        recordings = [RecordingRef.from_json(r, f"recordings[{i}]") for i, r in enumerate(recs)]
        bounds = bounds_from_json(data.get("bounds", []))
        fc = data.get("fit_channels", ["LO"])
        if not isinstance(fc, list) or not all(isinstance(c, str) for c in fc):
            raise ValueError("fit_channels must be a list of channel names")
        unknown = [c for c in fc if c not in CHANNELS]
        if unknown:
            raise ValueError(f"fit_channels: unknown channel {unknown[0]!r} "
                             f"(known: {', '.join(CHANNELS)})")
        settings = data.get("settings", {})
        if not isinstance(settings, Mapping):
            raise ValueError("settings must be an object")
        if "channels" in settings:
            raise ValueError("settings.channels: the channels to fit are fit_channels")
        try:
            options = RefineOptions.from_json({**settings, "channels": list(fc)})
        except (TypeError, ValueError) as exc:
            raise ValueError(f"settings: {exc}") from None
        hist = data.get("history", [])
        if not isinstance(hist, list):
            raise ValueError("history must be a list")
        history = [HistoryEntry.from_json(h, f"history[{i}]") for i, h in enumerate(hist)]
        lowpass = LowPass.from_json(data.get("lowpass"))
        extras = data.get("extras", {})
        if not isinstance(extras, Mapping):
            raise ValueError("extras must be an object")
        extras = dict(extras)
        for k in data:
            if k not in _KNOWN_KEYS:  # keep what a newer minor writer added
                extras.setdefault(k, data[k])
        return cls(
            preset=preset, recordings=recordings, bounds=bounds, settings=options,
            history=history, lowpass=lowpass,
            extras=json.loads(json.dumps(extras)),
            path=None if path is None else Path(path),
        )

    @classmethod
    def load(cls, path: str | Path) -> Session:
        """Read a session file; FormatError names the file and the problem."""
        data = read_json_file(path, "session")
        try:
            return cls.from_json(data, path=Path(path))
        except ValueError as exc:
            raise FormatError(f"not a valid session: {exc}", path) from None

    def save(self, path: str | Path | None = None) -> Path:
        """Write the session atomically (to ``path``, else where it came from).

        Saving to another folder rewrites the recordings' relative paths so they still point
        at the same files. Returns the path written.
        """
        if path is None:
            if self.path is None:
                raise UserError("the session has no file yet: give a path to save it to")
            path = self.path
        target = Path(path).resolve()
        folder = target.parent
        moved = [
            r if r.phones is not None else dataclasses.replace(
                r, path=stored_path(self.resolve(r), folder),
                labels=None if r.labels is None else stored_path(self.resolve(r.labels),
                                                                 folder))
            for r in self.recordings
        ]
        old = self.recordings
        self.recordings = moved
        try:
            write_json_atomic(target, self.to_json())
        except BaseException:
            self.recordings = old
            raise
        self.path = Path(path)
        return target


def export_preset(session: Session) -> Preset:
    """The session's current values as a stand-alone preset, with provenance."""
    preset = session.preset.copy()
    accepted = [e.id for e in session.history if e.accepted]
    prov = dict(preset.provenance)
    prov.pop("refined", None)
    prov.update({
        "exported_from": None if session.path is None else Path(session.path).name,
        "exported": now_iso(),
        "refinements_accepted": accepted,
    })
    preset.provenance = prov
    return preset


__all__ = [
    "DEFAULT_FREE", "DEFAULT_TRUST", "FIT", "FORMAT",
    "WILDCARD", "BoundKey",
    "HELD_OUT", "MIGRATIONS", "ROLES", "SCHEMA_VERSION", "VALIDATE", "HistoryEntry",
    "ParamBound", "RecordingRef", "Session", "default_bound",
    "default_trust", "export_preset", "fit_and_validation", "migrate", "now_iso",
]
