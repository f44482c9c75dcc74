"""Where a session's files are: the paths it stores, and the files they lead to.

A session may reference recordings and labels files wherever the user can read them. A path
is stored relative to the session file's folder (``/`` separators, ``../ema/x.mat`` for
``study/ema/`` beside ``study/sessions/``) when the two share a folder below the root of
their file system, and absolute otherwise (another drive, or nothing in common but ``/``),
so that a study folder can be moved or copied whole. Reading a path never writes anything;
the messages about a file name it and never quote its content (:mod:`core.files`).
"""

from __future__ import annotations

import os
from pathlib import Path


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
