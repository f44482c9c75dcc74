"""Sessions: the recordings, the preset being tuned, its bounds and the refinement history.

A session is plain data (no Qt, no jax) and one JSON file (SPEC section 4)::

    {"format": "coartic-session", "schema_version": 1,
     "model": {"variant": "monotone"},
     "label_map": {...},
     "recordings": [{"path": "../data/hprc/F01.mat", "sha256": "...", "format": "hprc",
                     "mapping": {...} | null, "rest_override": {"LO": 20.1},
                     "labels": "F01.TextGrid" | null}],
     "preset": {... a coartic-preset object ...},
     "bounds": [{"phoneme": "B", "channel": "LO", "param": "k_R",
                 "lower": 0, "upper": 1, "free": false, "trust": null}],
     "fit_channels": ["LO"],
     "settings": {"reg_lambda": 0.0, "max_iter": 200, ...},
     "history": [{"id": "r1", "time": "...", "channels": [...], "options": {...},
                  "seed": {preset}, "proposal": {preset}, "before": {...}, "after": {...},
                  "accepted": true | false | null, "status": "converged", "message": "...",
                  "random_seed": 0}],
     "extras": {...}}

Recording paths are relative to the session file's folder (``/`` separators); saving to
another folder rewrites them. ``bounds`` lists only explicit entries; ``"*"`` as phoneme or
channel makes an entry apply to all (see :meth:`Session.bound`). Files of an older
``schema_version`` are migrated on load (the chain in :data:`MIGRATIONS`); a newer one is
refused with a message. Saving is atomic (temporary file,
fsync, rename), so a crash mid-save leaves the previous file intact.
"""

from __future__ import annotations

import dataclasses
import datetime as _dt
import json
import math
import os
from collections.abc import Callable, Iterable, Mapping
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

from .errors import FormatError, UserError, shown
from .files import brief, check_regular, excerpt, os_reason
from .jsonio import read_json_file, write_json_atomic
from .labels import REST, LabelMap
from .loaders import load_recording
from .mapping import ChannelMapping
from .options import RefineOptions
from .params import CHANNELS, PARAM_SPECS, VARIANTS
from .preset import Preset, check_value
from .recording import Recording, Segment, file_checksum
from .timings import PHONES_FORMAT, phones_recording

FORMAT = "coartic-session"
SCHEMA_VERSION = 2

#: a recording's role in a session: fitted by the refinement, or only judging it
FIT, VALIDATE = "fit", "validate"
ROLES = (FIT, VALIDATE)

#: parameters a refinement may change unless the session says otherwise (for every phoneme,
#: except the rest class's target, which is the recording's rest value by definition)
DEFAULT_FREE: tuple[str, ...] = ("T", "q_bw", "q_fw", "c_bw", "c_fw")

#: default trust half-widths around the seed: in the parameter's unit, except for the
#: log-scale rates ``q_bw``/``q_fw`` where it is a factor (the box is [q / f, q * f])
DEFAULT_TRUST: dict[str, float] = {
    "T": 15.0, "a": 1.0, "q_bw": 10.0, "q_fw": 10.0, "c_bw": 1.5, "c_fw": 1.5, "k_R": 1.0,
    "b_bw": 1.0, "b_fw": 1.0, "p_bw": 4.0, "p_fw": 4.0, "dt": 0.05, "T_rate": 10.0,
}

#: the widest trust half-width (parameter unit) and trust factor (log-scale rates) accepted
_MAX_TRUST = 1e4
_MAX_TRUST_FACTOR = 1e8

BoundKey = tuple[str, str, str]  # (phoneme, channel, param); "*" = any phoneme / channel

#: the phoneme or channel of a bound entry that applies to all
WILDCARD = "*"


def _num(v: Any, where: str, allow_none: bool = False) -> float | None:
    if v is None and allow_none:
        return None
    if isinstance(v, bool) or not isinstance(v, (int, float)) or not math.isfinite(v):
        raise ValueError(f"{where} must be a finite number, not {brief(v)}")
    return float(v)


# -- bounds -------------------------------------------------------------------------------

@dataclass(frozen=True)
class ParamBound:
    """Bounds of one parameter in a refinement, whether it may change, and its trust box.

    ``trust``: half-width of the box around the seed the refinement may not leave (parameter
    unit; a factor >= 1 for ``q_bw``/``q_fw``); ``None`` = the default rule
    (:data:`DEFAULT_TRUST` times the settings' ``trust_scale``).
    """

    lower: float
    upper: float
    free: bool
    trust: float | None = None

    def to_json(self) -> dict[str, Any]:
        return {"lower": self.lower, "upper": self.upper, "free": self.free,
                "trust": self.trust}

    @classmethod
    def from_json(cls, data: Mapping[str, Any], where: str = "bound") -> ParamBound:
        """Validate one bounds entry; ValueError names the field. With a known ``param`` in
        ``data``, lower and upper must be values the parameter may take (a log-scale rate's
        lower bound above 0, ``k_R`` within [0, 1], ...: :func:`core.preset.check_value`)."""
        if not isinstance(data, Mapping):
            raise ValueError(f"{where} must be an object")
        lo = _num(data.get("lower"), f"{where}.lower")
        hi = _num(data.get("upper"), f"{where}.upper")
        name = data.get("param")
        spec = PARAM_SPECS.get(name) if isinstance(name, str) else None
        if spec is not None:
            check_value(spec.name, lo, f"{where}.lower: ")
            check_value(spec.name, hi, f"{where}.upper: ")
        if lo > hi:
            raise ValueError(f"{where}: lower {lo:g} is above upper {hi:g}")
        free = data.get("free", False)
        if not isinstance(free, bool):
            raise ValueError(f"{where}.free must be true or false")
        trust = _num(data.get("trust"), f"{where}.trust", allow_none=True)
        if trust is not None:
            if spec is not None and spec.log_scale:
                if not 1.0 <= trust <= _MAX_TRUST_FACTOR:
                    raise ValueError(f"{where}.trust of {spec.name} is a factor: it must be "
                                     f"between 1 and {_MAX_TRUST_FACTOR:g}, not {trust:g}")
            elif not 0.0 < trust <= _MAX_TRUST:
                raise ValueError(f"{where}.trust must be positive and at most {_MAX_TRUST:g}, "
                                 f"not {trust:g}")
        return cls(lo, hi, free, trust)


def default_bound(phoneme: str, channel: str, name: str) -> ParamBound:
    """The SPEC table's bounds; free if ``name`` is in :data:`DEFAULT_FREE` (rest's T fixed)."""
    if name not in PARAM_SPECS:
        raise KeyError(f"unknown parameter {name!r}")
    s = PARAM_SPECS[name]
    free = name in DEFAULT_FREE and not (phoneme == REST and name == "T")
    return ParamBound(s.lower, s.upper, free, None)


def default_trust(name: str, scale: float = 1.0) -> float:
    """The default trust half-width of a parameter (a factor for log-scale ones)."""
    t = DEFAULT_TRUST[name]
    return t ** scale if PARAM_SPECS[name].log_scale else t * scale


# -- recordings -----------------------------------------------------------------------------

#: the longest recording or labels path a session may store (characters)
_MAX_PATH = 4096

#: environment variable naming folders (separated by ``os.pathsep``) whose files a session
#: may reference although they lie outside the session's folder tree; ``*`` allows any folder
ALLOW_PATHS_ENV = "COARTIC_ALLOW_PATHS"

#: the recordings bundled with coartic: every session may reference them
BUNDLED_DATA = Path(__file__).resolve().parent.parent / "data"


def allowed_roots(session_folder: Path) -> list[Path] | None:
    """The folders whose trees a session in ``session_folder`` may reference: its own, the
    bundled data and those of :data:`ALLOW_PATHS_ENV`; None when that variable is ``*``."""
    roots = [session_folder.resolve(), BUNDLED_DATA]
    for item in os.environ.get(ALLOW_PATHS_ENV, "").split(os.pathsep):
        item = item.strip()
        if item == "*":
            return None
        if item:
            roots.append(Path(item).expanduser().resolve())
    return roots


def check_inside(path: Path, session_folder: Path, stored: str, what: str) -> None:
    """UserError unless ``path`` (resolved, symbolic links followed) lies in a folder tree
    the session may reference (:func:`allowed_roots`)."""
    roots = allowed_roots(session_folder)
    if roots is None:
        return
    real = path.resolve()
    if any(real == r or r in real.parents for r in roots):
        return
    raise UserError(f"the session's {what} path {shown(excerpt(stored, 80))} leads outside the "
                    f"session's folder ({shown(session_folder)}); refused. To allow it, add its "
                    f"folder to the environment variable {ALLOW_PATHS_ENV} (or open the file "
                    "directly)", stored)

@dataclass
class RecordingRef:
    """A recording as the session knows it: where it is, what it was, how it was read.

    ``path`` (and ``labels``) are relative to the session file's folder once the session has
    been saved (absolute before). ``mapping``: the loader's channel mapping as JSON (None =
    the loader's default for the format); ``rest_override``: rest values (mm) set by the user.
    ``id``: the recording's name in this session, unique and stable (results and history
    are keyed by it; the file name unless two recordings share one). ``role``: ``"fit"``
    (the refinement fits it) or ``"validate"`` (it only judges the fit). ``fit_span``:
    ``(start_s, end_s)`` of a fit recording's part used for fitting; the rest of it
    validates (None = all of it is fitted). ``phones``: a phone sequence synthesised in the
    session (format ``"phones"``), held inline with no file: ``path`` is then only its name,
    and the recording has no data (see :func:`core.timings.phones_recording`).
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

    @property
    def name(self) -> str:
        return Path(self.path).name

    def to_json(self) -> dict[str, Any]:
        out = {"id": self.id, "path": self.path, "sha256": self.sha256, "format": self.format,
               "mapping": self.mapping, "rest_override": dict(self.rest_override),
               "labels": self.labels, "role": self.role,
               "fit_span": None if self.fit_span is None else list(self.fit_span)}
        if self.phones is not None:
            out["phones"] = [[s.label, s.start, s.end] for s in self.phones]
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
            span = (_num(span[0], f"{where}.fit_span[0]"), _num(span[1], f"{where}.fit_span[1]"))
            if not span[1] > span[0]:
                raise ValueError(f"{where}.fit_span: the end {span[1]:g} s is not after the "
                                 f"start {span[0]:g} s")
        phones = data.get("phones")
        if phones is not None:
            phones = _phones_json(phones, f"{where}.phones")
        return cls(
            path=path, sha256=data.get("sha256"), format=data.get("format"),
            mapping=None if mapping is None else json.loads(json.dumps(mapping)),
            rest_override={str(k): _num(v, f"{where}.rest_override.{k}")
                           for k, v in rest.items()},
            labels=data.get("labels"), id=rid, role=role, fit_span=span, phones=phones,
        )


def _phones_json(data: Any, where: str) -> list[Segment]:
    """Inline phones ``[[label, start_s, end_s], ...]``, in time order and not overlapping."""
    if not isinstance(data, list) or not data:
        raise ValueError(f"{where} must be a non-empty list of [label, start_s, end_s]")
    out: list[Segment] = []
    for i, item in enumerate(data):
        if (not isinstance(item, list) or len(item) != 3 or not isinstance(item[0], str)):
            raise ValueError(f"{where}[{i}] must be [label, start_s, end_s]")
        a, b = _num(item[1], f"{where}[{i}][1]"), _num(item[2], f"{where}[{i}][2]")
        if not b > a or (out and a < out[-1].end - 1e-9):
            raise ValueError(f"{where}[{i}]: {a:g}-{b:g} s is empty, backwards or overlaps "
                             "the phone before")
        out.append(Segment(item[0], a, b))
    return out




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
    validation RMSE ``[seed, fit]``.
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
            "kept_seed": self.kept_seed,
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
                  "selection", "kept_seed"):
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
        )


# -- migrations -------------------------------------------------------------------------------

def _unique(name: str, taken: Iterable[str]) -> str:
    """``name``, or ``name-2``, ``name-3``... if it is taken."""
    taken = set(taken)
    out, k = name, 2
    while out in taken:
        out, k = f"{name}-{k}", k + 1
    return out


def _v1_to_v2(data: dict[str, Any]) -> dict[str, Any]:
    """Schema 2 gives every recording a stable id, a role and a fit span: a version-1
    session's recordings are all fitted whole, named by their file names."""
    recs, ids = [], []
    for r in data.get("recordings", []) or []:
        if isinstance(r, Mapping):
            r = dict(r)
            path = r.get("path")
            r.setdefault("id", _unique(Path(path).name if isinstance(path, str) else "", ids))
            r.setdefault("role", FIT)
            r.setdefault("fit_span", None)
            ids.append(r["id"])
        recs.append(r)
    if "recordings" in data:
        data["recordings"] = recs
    return data


#: ``MIGRATIONS[v]`` turns a schema-``v`` session object into a schema-``v + 1`` one; a change
#: of the layout adds an entry here and bumps :data:`SCHEMA_VERSION`.
MIGRATIONS: dict[int, Callable[[dict[str, Any]], dict[str, Any]]] = {1: _v1_to_v2}


def migrate(data: dict[str, Any]) -> dict[str, Any]:
    """Bring a session object of any supported schema version to :data:`SCHEMA_VERSION`."""
    version = data.get("schema_version")
    if isinstance(version, bool) or not isinstance(version, int) or version < 1:
        raise ValueError(f"schema_version must be a positive integer, not {version!r}")
    if version > SCHEMA_VERSION:
        raise ValueError(
            f"written by a newer coartic (schema_version {version}; this one reads up to "
            f"{SCHEMA_VERSION})"
        )
    while version < SCHEMA_VERSION:
        step = MIGRATIONS.get(version)
        if step is None:
            raise ValueError(f"no migration from schema_version {version}")
        data = step(dict(data))
        version += 1
        data["schema_version"] = version
    return data


# -- the session --------------------------------------------------------------------------------

_KNOWN_KEYS = {"format", "schema_version", "model", "label_map", "recordings", "preset",
               "bounds", "fit_channels", "settings", "history", "extras"}


@dataclass
class Session:
    """Everything a tuning session holds (plain data; the GUI and the command line share it).

    ``bounds``: explicit per-parameter settings keyed by (phoneme, channel, param); use
    :meth:`bound` to read them (it falls back to :func:`default_bound`). ``settings``: the
    refinement options (their ``channels`` are the channels to fit, :attr:`fit_channels`,
    written as ``fit_channels`` in the file). ``extras``: anything a front end
    wants to keep in the file (kept as is). ``path``: where the session was loaded from or
    last saved (not part of the data).
    """

    preset: Preset = field(default_factory=Preset)
    recordings: list[RecordingRef] = field(default_factory=list)
    bounds: dict[BoundKey, ParamBound] = field(default_factory=dict)
    settings: RefineOptions = field(default_factory=RefineOptions)
    history: list[HistoryEntry] = field(default_factory=list)
    extras: dict[str, Any] = field(default_factory=dict)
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
        """Set one parameter's bound (an explicit entry, unless it equals what the wildcards
        and defaults already give)."""
        if name not in PARAM_SPECS:
            raise KeyError(f"unknown parameter {name!r}")
        if bound.lower > bound.upper:
            raise ValueError(f"lower {bound.lower} is above upper {bound.upper}")
        key = (phoneme, channel, name)
        self.bounds.pop(key, None)
        if bound != self.bound(phoneme, channel, name):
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
        to the session's folder."""
        p = Path(ref.path if isinstance(ref, RecordingRef) else ref).expanduser()
        try:
            return p if p.is_absolute() else (self.folder / p).resolve()
        except (OSError, RuntimeError):  # a symbolic-link loop, a name too long
            return self.folder / p

    def resolve_checked(self, stored: str, what: str = "recording") -> Path:
        """:meth:`resolve`, refusing (UserError) a path outside the session's folder tree
        for a session read from a file (see :func:`check_inside`)."""
        path = self.resolve(stored)
        if self.path is not None:
            check_inside(path, self.folder, stored, what)
        return path

    def _relative(self, path: Path, folder: Path) -> str:
        try:
            return Path(os.path.relpath(path, folder)).as_posix()
        except ValueError:  # another drive
            return Path(path).as_posix()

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

        def stored(p: Path) -> str:
            return self._relative(p, self.folder) if self.path else p.as_posix()

        ref = RecordingRef(
            path=stored(path), sha256=file_checksum(path), format=rec.format,
            mapping=rec.mapping.to_json(),
            labels=None if labels is None else stored(Path(labels).resolve()),
            id=_unique(path.name, (r.id for r in self.recordings)),
        )
        return ref, rec

    def add(self, ref: RecordingRef, index: int | None = None) -> RecordingRef:
        """Put a reference into the session (at ``index``, else last); an id already taken
        gets a suffix."""
        if not ref.id or any(r.id == ref.id for r in self.recordings):
            ref.id = _unique(ref.id or ref.name, (r.id for r in self.recordings))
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
                           id=_unique(name, (r.id for r in self.recordings)))
        return ref, rec

    def load_recording(self, ref: RecordingRef, *, accept_changed: bool = False) -> Any:
        """Load one referenced recording; UserError says what is wrong (missing, changed,
        unreadable), naming the file."""
        if ref.phones is not None:
            return phones_recording(ref.phones, ref.path)
        path = self.resolve_checked(ref.path, "recording")
        labels = None
        if ref.labels:
            labels = self.resolve_checked(ref.labels, "labels")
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
        return rec

    def load_all(self, *, accept_changed: bool = False
                 ) -> tuple[list[tuple[RecordingRef, Recording]], list[str]]:
        """Every recording that loads, with its reference, and one message per recording
        that does not (missing, changed, unreadable). Never raises for one bad recording."""
        pairs: list[tuple[RecordingRef, Recording]] = []
        problems: list[str] = []
        for ref in self.recordings:
            try:
                pairs.append((ref, self.load_recording(ref, accept_changed=accept_changed)))
            except UserError as exc:
                problems.append(str(exc))
            except Exception as exc:  # noqa: BLE001 - a loader bug must not lose the session
                problems.append(f"{ref.path}: cannot be read ({type(exc).__name__}: {exc})")
        return pairs, problems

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
        bounds = [
            {"phoneme": ph, "channel": ch, "param": n, **b.to_json()}
            for (ph, ch, n), b in sorted(self.bounds.items())
        ]
        out: dict[str, Any] = {
            "format": FORMAT,
            "schema_version": SCHEMA_VERSION,
            "model": {"variant": self.preset.variant},
            "label_map": self.preset.label_map.to_json(),
            "recordings": [r.to_json() for r in self.recordings],
            "preset": self.preset.to_json(),
            "bounds": bounds,
            "fit_channels": list(self.fit_channels),
            "settings": {k: v for k, v in self.settings.to_json().items() if k != "channels"},
            "history": [h.to_json() for h in self.history],
        }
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
        bl = data.get("bounds", [])
        if not isinstance(bl, list):
            raise ValueError("bounds must be a list of {phoneme, channel, param, ...}")
        bounds: dict[BoundKey, ParamBound] = {}
        for i, b in enumerate(bl):
            where = f"bounds[{i}]"
            if not isinstance(b, Mapping):
                raise ValueError(f"{where} must be an object")
            ph, ch, n = b.get("phoneme"), b.get("channel"), b.get("param")
            if not all(isinstance(v, str) for v in (ph, ch, n)):
                raise ValueError(f"{where} needs phoneme, channel and param strings")
            if n not in PARAM_SPECS:
                raise ValueError(f"{where}: unknown parameter {n!r}")
            bounds[(ph, ch, n)] = ParamBound.from_json(b, where)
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
        extras = data.get("extras", {})
        if not isinstance(extras, Mapping):
            raise ValueError("extras must be an object")
        extras = dict(extras)
        for k in data:
            if k not in _KNOWN_KEYS:  # keep what a newer minor writer added
                extras.setdefault(k, data[k])
        return cls(
            preset=preset, recordings=recordings, bounds=bounds, settings=options,
            history=history,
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
                r, path=self._relative(self.resolve(r), folder),
                labels=None if r.labels is None else self._relative(self.resolve(r.labels),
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


#: what the validation part of a split recording is called: ``"<id> (held out)"``
HELD_OUT = "{} (held out)"


def fit_and_validation(pairs: Iterable[tuple[RecordingRef, Recording]]
                       ) -> tuple[list[tuple[str, Recording]], list[tuple[str, Recording]]]:
    """The named recordings a refinement fits, and those that judge it.

    A ``fit`` recording is fitted whole, or, with a ``fit_span``, on the frames inside the
    span while the frames outside validate (as ``"<id> (held out)"``); a ``validate``
    recording only validates; recordings without phone labels are in neither. Each part
    keeps all of the recording's labels and its rest
    values (the other part's frames are missing data)."""
    fit: list[tuple[str, Recording]] = []
    val: list[tuple[str, Recording]] = []
    for ref, rec in pairs:
        if not rec.phones:
            continue  # nothing to fit, nothing to judge: the model stays at rest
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


def now_iso() -> str:
    """The current time as an ISO 8601 string (UTC, seconds)."""
    return _dt.datetime.now(_dt.UTC).replace(microsecond=0).isoformat()


__all__ = [
    "ALLOW_PATHS_ENV", "BUNDLED_DATA", "DEFAULT_FREE", "DEFAULT_TRUST", "FIT", "FORMAT",
    "HELD_OUT", "MIGRATIONS", "ROLES", "SCHEMA_VERSION", "VALIDATE", "HistoryEntry",
    "ParamBound", "RecordingRef", "Session", "allowed_roots", "check_inside", "default_bound",
    "default_trust", "export_preset", "fit_and_validation", "migrate", "now_iso",
]
