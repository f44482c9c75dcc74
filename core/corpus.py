"""Corpora into sessions: recordings gathered from files, folders, EMU databases and lists.

A *source* is a recording file, a folder (every recording coartic reads under it, at any
depth; each takes its labels sidecar as :func:`core.loaders.load_recording` finds it) or an
EMU database folder (the one with its ``*_DBconfig.json``: the bundles ``*_bndl/*_bndl.json``
of its sessions ``*_ses``). A *list file* names sources one a line, each with an optional
role (``fit`` | ``validate``) and speaker (:func:`read_list`).

A recording's speaker is, in this order: the speaker column of the list file, the speaker
pattern (:func:`speaker_from_name`: the first group of a regular expression searched in the
file name, or the whole match), the EMU session the bundle lies in; else none (the recording
is a speaker of its own). The same file given twice is taken once, as it was first given.

Nothing here raises for one bad source: each problem is one line in a list, and whatever is
usable is kept (:func:`gather`, :func:`build_session`).
"""

from __future__ import annotations

import os
import re
from collections import Counter
from dataclasses import dataclass, field
from pathlib import Path

from .errors import (
    FormatError,
    Progress,
    UserError,
    read_or_why,
    shown,
    stop_if_asked,
)
from .files import MAX_JSON_BYTES, read_bounded
from .loaders import detect_format
from .preset import Preset
from .recording import Recording
from .recording_refs import FIT, ROLES, RecordingRef, unique_name
from .session import Session

#: the suffix of an EMU database's config, session folders and bundle folders
DBCONFIG, SESSION_SUFFIX, BUNDLE_SUFFIX = "_DBconfig.json", "_ses", "_bndl"


@dataclass
class Source:
    """One recording file asked for: its path, role and the speaker given for it (None =
    from the pattern or the EMU session, see :func:`speaker_of`)."""

    path: Path
    role: str = FIT
    speaker: str | None = None


@dataclass
class Gathered:
    """The recording files found, the problems met, and how many files under the folders
    were not recordings (skipped without a word each)."""

    sources: list[Source] = field(default_factory=list)
    problems: list[str] = field(default_factory=list)
    skipped: int = 0

    def extend(self, other: Gathered) -> None:
        self.sources += other.sources
        self.problems += other.problems
        self.skipped += other.skipped


def is_emu_database(folder: Path) -> bool:
    """Whether ``folder`` is an EMU database: it holds a ``*_DBconfig.json``."""
    try:
        return folder.is_dir() and any(p.name.endswith(DBCONFIG) and p.is_file()
                                       for p in folder.iterdir())
    except OSError:
        return False


def emu_session(path: Path) -> str | None:
    """The EMU session a bundle ``SESSION_ses/NAME_bndl/NAME_bndl.json`` lies in, else None."""
    ses = path.parent.parent.name
    if path.parent.name.endswith(BUNDLE_SUFFIX) and ses.endswith(SESSION_SUFFIX):
        return ses[: -len(SESSION_SUFFIX)] or None
    return None


def _is_recording(path: Path, found: Gathered) -> bool:
    """Whether a file under a folder is a recording (by its content); a file that cannot be
    read at all (a FIFO, no permission) is a problem, one that is no recording is skipped."""
    if path.name.endswith(DBCONFIG):
        found.skipped += 1
        return False
    try:
        detect_format(path)
        return True
    except FormatError:
        found.skipped += 1
    except UserError as exc:
        found.problems.append(str(exc))
    return False


def _emu_database(folder: Path, role: str, speaker: str | None,
                  progress: Progress | None = None) -> Gathered:
    """The bundles of an EMU database's sessions; a bundle folder without its bundle file is
    listed as a problem."""
    found = Gathered()
    sessions = sorted(p for p in folder.iterdir() if p.is_dir() and p.name.endswith(
        SESSION_SUFFIX))
    for ses in sessions:
        for bndl in sorted(p for p in ses.iterdir() if p.is_dir()
                           and p.name.endswith(BUNDLE_SUFFIX)):
            stop_if_asked(progress, len(found.sources))
            files = sorted(p for p in bndl.glob(f"*{BUNDLE_SUFFIX}.json") if p.is_file())
            if not files:
                found.problems.append(f"{shown(bndl)}: an EMU bundle folder without its "
                                      f"{BUNDLE_SUFFIX}.json: skipped")
            found.sources += [Source(f, role, speaker) for f in files]
    if not found.sources and not found.problems:
        found.problems.append(f"{shown(folder)}: an EMU database without bundles (no "
                              f"*{SESSION_SUFFIX}/*{BUNDLE_SUFFIX}/*{BUNDLE_SUFFIX}.json)")
    return found


def _folder(folder: Path, role: str, speaker: str | None,
            progress: Progress | None = None) -> Gathered:
    """Every recording under ``folder`` (hidden folders and files left out), in name order."""
    found = Gathered()
    for root, dirs, files in os.walk(folder, onerror=lambda exc: found.problems.append(
            f"{shown(exc.filename or folder)}: cannot be listed ({exc.strerror or exc})")):
        stop_if_asked(progress, len(found.sources))
        dirs[:] = sorted(d for d in dirs if not d.startswith("."))
        for name in sorted(files):
            path = Path(root) / name
            if not name.startswith(".") and _is_recording(path, found):
                found.sources.append(Source(path, role, speaker))
    if not found.sources:
        found.problems.append(f"{shown(folder)}: no recordings in this folder ("
                              f"{found.skipped} file(s), none a recording coartic reads)")
    return found


def expand(path: str | Path, role: str = FIT, speaker: str | None = None,
           progress: Progress | None = None) -> Gathered:
    """The recording files of one source (a file, a folder, an EMU database). ``progress``
    is told the recordings found so far (of a total of 0: not known yet) at each folder
    listed; when it returns True, the listing stops (:class:`~core.errors.Cancelled`)."""
    path = Path(path).expanduser()
    if not os.path.lexists(path):
        return Gathered(problems=[f"{shown(path)}: not found"])
    if path.is_dir():
        return (_emu_database if is_emu_database(path) else _folder)(path, role, speaker,
                                                                     progress)
    return Gathered(sources=[Source(path, role, speaker)])


def _fields(line: str) -> list[str]:
    """A list file line's fields: split at tabs when it has any (paths with spaces), else at
    white space; a ``#`` at the start or after white space begins a comment."""
    line = re.sub(r"(^|\s)#.*", "", line).strip()
    if not line:
        return []
    return [f.strip() for f in line.split("\t") if f.strip()] if "\t" in line else line.split()


def read_list(path: str | Path) -> Gathered:
    """The sources a list file names: ``PATH [ROLE] [SPEAKER]`` a line (``-`` for a role
    left at ``fit``; two fields are a path and a role, or a path and a speaker), relative
    paths taken from the list file's folder. A missing path or a bad line is a problem;
    the other lines are read. A list file that cannot be read raises UserError."""
    path = Path(path)
    data = read_bounded(path, MAX_JSON_BYTES, "list file")
    try:
        text = data.decode("utf-8-sig")
    except UnicodeDecodeError as exc:
        raise FormatError(f"the list file is not UTF-8 text (byte {exc.start})", path) from None
    found = Gathered()
    for n, line in enumerate(text.splitlines(), start=1):
        parts = _fields(line)
        if not parts:
            continue
        role, speaker = FIT, None
        rest = parts[1:]
        if len(rest) == 1:
            role, speaker = (rest[0], None) if rest[0] in ROLES else (FIT, rest[0])
        elif len(rest) == 2:
            role, speaker = (FIT if rest[0] == "-" else rest[0]), rest[1]
        if len(rest) > 2 or role not in ROLES:
            found.problems.append(f"{shown(path)}: line {n}: expected PATH [fit|validate] "
                                  "[SPEAKER]: skipped")
            continue
        source = Path(parts[0]).expanduser()
        found.extend(expand(source if source.is_absolute() else path.parent / source,
                            role, speaker))
    if not found.sources and not found.problems:
        found.problems.append(f"{shown(path)}: the list file names no recordings")
    return found


def speaker_from_name(pattern: re.Pattern[str], name: str) -> str | None:
    """The speaker a file name gives: ``pattern``'s first group where it has groups, else
    its whole match; None when it does not match (or matches empty)."""
    m = pattern.search(name)
    if m is None:
        return None
    return (m.group(1) if pattern.groups else m.group(0)) or None


def compile_pattern(text: str) -> re.Pattern[str]:
    """A speaker pattern (UserError naming it when it is not a regular expression)."""
    try:
        return re.compile(text)
    except re.error as exc:
        raise UserError(f"the speaker pattern '{text}' is not a regular expression ({exc})"
                        ) from None


def speaker_of(source: Source, pattern: re.Pattern[str] | None) -> str | None:
    """A source's speaker: the one given, else from the file name, else its EMU session."""
    if source.speaker:
        return source.speaker
    if pattern is not None:
        named = speaker_from_name(pattern, source.path.name)
        if named:
            return named
    return emu_session(source.path)


def _pattern_problems(sources: list[Source], pattern: re.Pattern[str]) -> list[str]:
    misses = [s.path.name for s in sources if not s.speaker
              and speaker_from_name(pattern, s.path.name) is None]
    if not misses:
        return []
    asked = [s for s in sources if not s.speaker]
    if len(misses) == len(asked):
        return [f"the speaker pattern '{pattern.pattern}' matches no file name (e.g. "
                f"{shown(misses[0])}): no speaker taken from it"]
    return [f"the speaker pattern '{pattern.pattern}' does not match {len(misses)} of "
            f"{len(asked)} file names (e.g. {shown(misses[0])}): their speaker is not set "
            "by it"]


def open_sources(session: Session, sources: list[Source],
                 pattern: re.Pattern[str] | None = None, progress: Progress | None = None
                 ) -> tuple[list[tuple[RecordingRef, Recording]], list[str]]:
    """Read every source as ``session`` would hold it, in the order given, with its role and
    speaker; nothing is added to the session. One problem a recording that does not load,
    one a file given more than once or already in the session (taken once), and one for a
    pattern that misses file names. The ids are unique among the session's and the batch's.
    ``progress(done, total)`` after each source; True from it stops (:class:`Cancelled`)."""
    problems = [] if pattern is None or not sources else _pattern_problems(sources, pattern)
    held = {session.resolve(r): r.id for r in session.recordings if r.phones is None}
    seen: dict[Path, Source] = {}
    pairs: list[tuple[RecordingRef, Recording]] = []
    taken = {r.id for r in session.recordings}
    for k, src in enumerate(sources):
        stop_if_asked(progress, k, len(sources))
        key = src.path.resolve()
        if key in held:
            problems.append(f"{shown(src.path)}: already in the session (as {held[key]}): "
                            "not added again")
            continue
        if key in seen:
            problems.append(f"{shown(src.path)}: given more than once; taken once (as "
                            f"{seen[key].role})")
            continue
        seen[key] = src
        opened, why = read_or_why(lambda src=src: session.open_recording(src.path),
                                  shown(src.path))
        if opened is None:
            problems.append(why)
            continue
        ref, rec = opened
        ref.id = unique_name(ref.id, taken)
        taken.add(ref.id)
        ref.role, ref.speaker = src.role, speaker_of(src, pattern)
        pairs.append((ref, rec))
    if progress is not None:
        progress(len(sources), len(sources))
    return pairs, problems


def build_session(sources: list[Source], preset: Preset, out: str | Path,
                  pattern: re.Pattern[str] | None = None) -> tuple[Session, list[str]]:
    """A session (to be saved at ``out``, not written) starting from ``preset`` with every
    source that loads (:func:`open_sources`)."""
    session = Session.new(preset)
    session.path = Path(out).resolve()
    pairs, problems = open_sources(session, sources, pattern)
    for ref, _ in pairs:
        session.add(ref)
    return session, problems


def summary(session: Session) -> list[str]:
    """Lines counting the session's recordings per role and, within it, per speaker."""
    lines = [f"{len(session.recordings)} recording(s)"]
    for role in ROLES:
        refs = [r for r in session.recordings if r.role == role]
        if refs:
            per = Counter(r.speaker or "(own speaker)" for r in refs)
            lines.append(f"  {role}: {len(refs)} ("
                         + ", ".join(f"{k} {v}" for k, v in sorted(per.items())) + ")")
    return lines
