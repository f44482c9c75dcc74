"""Files a user owns: read only regular files, read them bounded, write them atomically.

Every reader of a user's file goes through :func:`open_regular` / :func:`read_bounded`, which
refuse what is not a regular file (a FIFO, ``/dev/zero``, a folder) before reading and never
read more than a limit; every writer goes through :func:`atomic_write` (a temporary file in the
same folder, flush, fsync, rename), so a crash or a kill mid-write leaves either the old file
or the complete new one. Messages name a file with :func:`shown` (safe to print under any
locale) and quote content only through :func:`excerpt`.
"""

from __future__ import annotations

import contextlib
import errno
import os
import stat
import tempfile
from collections.abc import Iterator
from pathlib import Path
from typing import IO, Any

from .errors import FormatError, UserError, shown

__all__ = [
    "BUNDLED_SESSIONS", "DEFAULT_PRESET", "bundled", "write_atomic",
    "MAX_JSON_BYTES", "MAX_RECORDING_BYTES", "atomic_write", "brief", "check_regular", "excerpt",
    "os_reason", "read_bounded", "shown",
]

#: the bundled ``sessions/`` folder beside the package: the demo sessions, the default preset
BUNDLED_SESSIONS = Path(__file__).resolve().parent.parent / "sessions"
#: the bundled preset a session without values starts from (a file of BUNDLED_SESSIONS)
DEFAULT_PRESET = "demo_preset.json"


def bundled(name: str) -> Path:
    """A file of the bundled ``sessions/`` folder (the demo session, the default preset)."""
    return BUNDLED_SESSIONS / name


#: the largest recording file read (bytes): far above any articulography session
MAX_RECORDING_BYTES = 4 << 30
#: the largest JSON file read (sessions, presets, mappings, label sidecars)
MAX_JSON_BYTES = 64 << 20


def os_reason(exc: OSError) -> str:
    """A short reason for an OSError, without repeating the file name."""
    if exc.errno == errno.ENAMETOOLONG:
        return "the file name or path is too long"
    return exc.strerror or str(exc) or type(exc).__name__


def excerpt(text: str | bytes, limit: int = 24) -> str:
    """A short, escaped quotation of file content for a message (never more than ``limit``
    characters of it)."""
    if isinstance(text, bytes):
        text = text.decode("utf-8", "backslashreplace")
    cut = text[:limit]
    quoted = ascii(cut)
    return quoted + ("..." if len(text) > limit else "")


def brief(value: object, limit: int = 24) -> str:
    """A value read from a file, for a message: strings as :func:`excerpt`, anything else as
    its (shortened) repr."""
    if isinstance(value, str | bytes):
        return excerpt(value, limit)
    text = repr(value)
    return text if len(text) <= limit else text[:limit] + "..."


def check_regular(path: str | Path, what: str = "file") -> os.stat_result:
    """The file's stat if it is a regular file; UserError otherwise (missing, a folder, a
    FIFO, a device, a name too long, no permission)."""
    try:
        st = os.stat(path)
    except FileNotFoundError:
        raise FormatError("no such file", path) from None
    except OSError as exc:
        raise FormatError(f"cannot read the {what} ({os_reason(exc)})", path) from None
    except ValueError:  # a NUL character in the name
        raise FormatError(f"cannot read the {what} (the name holds a NUL character)",
                          path) from None
    if stat.S_ISDIR(st.st_mode):
        raise FormatError(f"is a folder, not a {what}", path)
    if not stat.S_ISREG(st.st_mode):
        kind = ("a FIFO (named pipe)" if stat.S_ISFIFO(st.st_mode)
                else "a device" if stat.S_ISCHR(st.st_mode) or stat.S_ISBLK(st.st_mode)
                else "a socket" if stat.S_ISSOCK(st.st_mode) else "not a regular file")
        raise FormatError(f"is {kind}, not a {what}: coartic reads regular files only", path)
    return st


@contextlib.contextmanager
def open_regular(path: str | Path, what: str = "file") -> Iterator[tuple[IO[bytes], int]]:
    """Open a regular file for reading without blocking on a FIFO swapped in after the check;
    yields ``(binary file, size)``."""
    check_regular(path, what)
    flags = os.O_RDONLY | getattr(os, "O_NONBLOCK", 0) | getattr(os, "O_NOCTTY", 0)
    try:
        fd = os.open(path, flags)
    except OSError as exc:
        raise UserError(f"cannot read the {what} ({os_reason(exc)})", path) from None
    st = os.fstat(fd)
    if not stat.S_ISREG(st.st_mode):
        os.close(fd)
        raise UserError(f"is not a regular file, not a {what}", path)
    if hasattr(os, "set_blocking"):
        os.set_blocking(fd, True)
    with os.fdopen(fd, "rb") as fh:
        yield fh, st.st_size


def read_bounded(path: str | Path, limit: int, what: str = "file",
                 head: int | None = None) -> bytes:
    """The bytes of a regular file of at most ``limit`` bytes (FormatError if larger); with
    ``head``, only its first ``head`` bytes."""
    with open_regular(path, what) as (fh, size):
        if size > limit:
            raise FormatError(f"too large for a {what} ({size:,} bytes; the limit is "
                              f"{limit:,})", path)
        try:
            data = _read_upto(fh, limit + 1 if head is None else head, size)
        except OSError as exc:
            raise UserError(f"cannot read the {what} ({os_reason(exc)})", path) from None
        except MemoryError:
            raise UserError(f"cannot read the {what}: its {size:,} bytes do not fit in the "
                            "memory this process may use", path) from None
    if len(data) > limit:
        raise FormatError(f"too large for a {what} (over {limit:,} bytes)", path)
    return data


#: the most :func:`_read_upto` asks for at once beyond the file's size
_CHUNK = 1 << 20


def _read_upto(fh: IO[bytes], want: int, size: int) -> bytes:
    """At most ``want`` bytes of ``fh``: first as many as its ``size`` says and one more (to
    see it grew), then on in chunks. Never a buffer of ``want`` bytes up front: Python
    allocates the whole of ``read(n)`` first, which fails under an address-space limit."""
    parts: list[bytes] = []
    got, step = 0, min(want, size + 1)
    while got < want:
        part = fh.read(step)
        if not part:
            break
        parts.append(part)
        got += len(part)
        step = min(_CHUNK, want - got)
    return b"".join(parts)


def _read_umask() -> int:
    mask = os.umask(0)
    os.umask(mask)
    return mask


_UMASK = _read_umask()  # once, at import: os.umask is process-wide


@contextlib.contextmanager
def atomic_write(path: str | Path, mode: str = "w", *, newline: str | None = None,
                 make_folders: bool = False) -> Iterator[IO[Any]]:
    """Write ``path`` so that a crash never leaves a half-written file.

    Yields a file object on a temporary file in the same folder; on a clean exit it is
    flushed, fsync'ed and renamed over ``path`` (which keeps its permissions; a new file gets
    the ordinary ones, 0666 minus the umask). On an error the temporary file is removed and
    ``path`` is untouched. The folder must exist (UserError otherwise: nothing is created
    silently), unless ``make_folders``.
    """
    path = Path(path)
    folder = path.parent
    if make_folders and not os.path.isdir(folder):
        try:
            folder.mkdir(parents=True, exist_ok=True)
        except OSError as exc:
            raise UserError(f"cannot create its folder ({os_reason(exc)})", path) from None
    if not os.path.isdir(folder):  # (os.path never raises for a name too long)
        raise UserError(f"the folder {shown(folder)} does not exist (create it first)", path)
    if os.path.isdir(path):
        raise UserError("is a folder: give a file name to write", path)
    try:
        fd, tmp = tempfile.mkstemp(prefix=".coartic.", suffix=".tmp", dir=folder)
    except OSError as exc:
        raise UserError(f"cannot write ({os_reason(exc)})", path) from None
    try:
        try:
            mode_bits = path.stat().st_mode & 0o777
        except OSError:
            mode_bits = 0o666 & ~_UMASK
        os.chmod(tmp, mode_bits)
        if "b" in mode:
            fh = os.fdopen(fd, mode)
        else:
            fh = os.fdopen(fd, mode, encoding="utf-8", newline=newline)
        with fh:
            yield fh
            fh.flush()
            os.fsync(fh.fileno())
        try:
            os.replace(tmp, path)
        except OSError as exc:
            raise UserError(f"cannot write ({os_reason(exc)})", path) from None
        with contextlib.suppress(OSError):  # make the rename itself durable
            dfd = os.open(folder, os.O_RDONLY)
            try:
                os.fsync(dfd)
            finally:
                os.close(dfd)
    except BaseException as exc:
        with contextlib.suppress(OSError):
            os.unlink(tmp)
        if isinstance(exc, OSError):
            raise UserError(f"cannot write ({os_reason(exc)})", path) from None
        raise


def write_atomic(path: str | Path, data: bytes) -> None:
    """Write ``data`` to ``path`` through :func:`atomic_write`."""
    with atomic_write(path, "wb") as fh:
        fh.write(data)
