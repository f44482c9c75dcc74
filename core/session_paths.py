"""Where a session's files are: the paths it stores, and the files they lead to.

A session may reference recordings and labels files wherever the user can read them. A path
is stored relative to the session file's folder (``/`` separators, ``../ema/x.mat`` for
``study/ema/`` beside ``study/sessions/``) when the two share a folder below the root of
their file system, and absolute otherwise (another drive, or nothing in common but ``/``),
so that a study folder can be moved or copied whole. Reading a path never writes anything;
the messages about a file name it and never quote its content (:mod:`core.files`).

When the data has moved, :func:`find_again` finds the recordings under a folder the user
names, by file name, checked by the checksum the session holds (*Relink…* in the window).
"""

from __future__ import annotations

import os
from collections.abc import Iterable
from dataclasses import dataclass
from pathlib import Path, PurePosixPath

from .errors import Progress, UserError, shown, stop_if_asked
from .recording import file_checksum


def stored_path(path: str | Path, folder: str | Path) -> str:
    """How a session in ``folder`` stores ``path``: relative to ``folder`` when they share a
    folder below their file system's root, else absolute; ``/`` separators either way."""
    path, folder = Path(os.path.abspath(path)), Path(os.path.abspath(folder))
    try:
        common = Path(os.path.commonpath([path, folder]))
        if common == Path(common.anchor):  # nothing in common but the root
            return path.as_posix()
        return Path(os.path.relpath(path, folder)).as_posix()
    except ValueError:  # another drive
        return path.as_posix()


def resolve_stored(stored: str | Path, folder: str | Path) -> Path:
    """The file a path stored by a session in ``folder`` leads to (absolute; a relative path
    is taken from ``folder``, symbolic links followed where they can be)."""
    p = Path(stored).expanduser()
    if p.is_absolute():
        return p
    try:
        return (Path(folder) / p).resolve()
    except (OSError, RuntimeError):  # a symbolic-link loop, a name too long
        return Path(folder) / p


@dataclass
class Found:
    """Where :func:`find_again` found a recording (and its labels file, if it has one)."""

    path: Path
    labels: Path | None = None


def files_by_name(folder: str | Path, progress: Progress | None = None
                  ) -> dict[str, list[Path]]:
    """Every file under ``folder`` (at any depth; hidden folders left out) by its name, in
    path order. A folder that cannot be listed is skipped. ``progress(0, 0)`` at each
    folder: True stops the listing (:class:`~core.errors.Cancelled`)."""
    out: dict[str, list[Path]] = {}
    for root, dirs, files in os.walk(folder):
        stop_if_asked(progress)
        dirs[:] = sorted(d for d in dirs if not d.startswith("."))
        for name in sorted(files):
            out.setdefault(name, []).append(Path(root) / name)
    return out


def find_again(wanted: Iterable[tuple[str, str, str | None, str | None]],
               folder: str | Path, progress: Progress | None = None
               ) -> tuple[dict[str, Found], list[str]]:
    """Recordings that moved, found again under ``folder`` by their file name and checked by
    their checksum: ``wanted`` is ``(key, stored path, sha256 or None, stored labels path or
    None)`` a recording. Returns the recordings found by key, and one problem a recording
    not found (none of that name, or none with its checksum: changed, or several without a
    checksum to tell them apart). A labels file is looked for beside the recording found,
    else by its name under ``folder`` (it has no checksum: one of that name, or none).
    ``progress`` as for :func:`files_by_name`, and before each checksum."""
    index = files_by_name(folder, progress)
    found: dict[str, Found] = {}
    problems: list[str] = []
    where = shown(folder)
    for key, stored, sha256, labels in wanted:
        name = PurePosixPath(stored).name
        candidates = index.get(name, [])
        if sha256:
            def same(p: Path, want: str = sha256) -> bool:
                stop_if_asked(progress)
                try:
                    return file_checksum(p) == want
                except (OSError, UserError):  # unreadable, a FIFO, too large
                    return False

            matching = [p for p in candidates if same(p)]
        else:
            matching = candidates if len(candidates) == 1 else []
        if not matching:
            problems.append(f"{shown(name)}: not found under {where}" if not candidates else
                            f"{shown(name)}: {len(candidates)} file(s) of that name under "
                            f"{where}, none " + ("with the checksum the session holds "
                                                 "(changed?)" if sha256 else
                                                 "to tell apart (the session holds no "
                                                 "checksum)"))
            continue
        hit = Found(matching[0])
        if labels:
            lname = PurePosixPath(labels).name
            beside = hit.path.parent / lname
            others = index.get(lname, [])
            hit.labels = beside if beside.is_file() else (others[0] if len(others) == 1
                                                           else None)
            if hit.labels is None:
                problems.append(f"{shown(name)}: its labels file {shown(lname)} is not "
                                f"under {where}")
                continue
        found[key] = hit
    return found, problems
