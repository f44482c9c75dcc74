"""Errors a user can act on: each names the file (where there is one) and the problem."""

from __future__ import annotations

import os
import re
from collections.abc import Callable
from pathlib import Path
from typing import TypeVar

T = TypeVar("T")

#: a long task's report: ``progress(done, total)`` after each step; True from it stops the
#: task (it raises :class:`Cancelled`)
Progress = Callable[[int, int], bool]


def shown(path: str | Path | bytes) -> str:
    """A file name safe to print under any locale: bytes that are not UTF-8 (kept by Python
    as surrogates) and control characters are shown as escapes."""
    raw = os.fsencode(path) if isinstance(path, str | Path) else bytes(path)
    text = raw.decode("utf-8", "backslashreplace")
    if any(c < " " or c == "\x7f" for c in text):
        text = "".join(c if c >= " " and c != "\x7f" else ascii(c)[1:-1] for c in text)
    return text


def _printable(text: str) -> str:
    """``text`` with any lone surrogate (an undecodable byte of a file name) escaped."""
    try:
        text.encode("utf-8")
        return text
    except UnicodeEncodeError:
        pass
    try:
        return text.encode("utf-8", "surrogateescape").decode("utf-8", "backslashreplace")
    except UnicodeEncodeError:
        return text.encode("utf-8", "backslashreplace").decode("utf-8")


#: the longest message a UserError carries, and the longest quotation inside it
MAX_MESSAGE = 400
_QUOTED = re.compile("'[^']{40,}'|\"[^\"]{40,}\"")


def _bounded(text: str) -> str:
    """``text`` with long quotations (of file content) cut to a short excerpt, and at most
    :data:`MAX_MESSAGE` characters long."""
    text = _QUOTED.sub(lambda m: m.group(0)[:25] + "..." + m.group(0)[0], text)
    return text if len(text) <= MAX_MESSAGE else text[: MAX_MESSAGE - 3] + "..."


class UserError(Exception):
    """A problem with the user's input, reported as one line (no traceback)."""

    def __init__(self, message: str, path: str | Path | None = None):
        self.path = None if path is None else str(path)
        message = _bounded(_printable(" ".join(str(message).split())))  # one line, printable
        super().__init__(f"{shown(self.path)}: {message}" if self.path else message)
        self.message = message


class FormatError(UserError):
    """A file that cannot be read as the format it claims (or any format we know)."""


class Cancelled(Exception):
    """A long task stopped because its :data:`Progress` callback asked it to."""


def stop_if_asked(progress: Progress | None, done: int = 0, total: int = 0) -> None:
    """:class:`Cancelled` when ``progress(done, total)`` asks to stop (``total`` 0: not
    known yet)."""
    if progress is not None and progress(done, total):
        raise Cancelled("stopped")


def read_or_why(read: Callable[[], T], name: str) -> tuple[T | None, str]:
    """``read()`` and "", or None and the one line saying why it failed: a
    :class:`UserError`'s own message, any other exception (a loader's bug) with the file's
    ``name``; so that one recording that cannot be read never loses the others."""
    try:
        return read(), ""
    except UserError as exc:
        return None, str(exc)
    except Exception as exc:  # noqa: BLE001 - a loader bug must not lose the rest
        return None, f"{name}: cannot be read ({type(exc).__name__}: {exc})"
