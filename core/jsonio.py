"""JSON files: one reader for sessions, presets, mappings and label sidecars, one atomic writer.

The reader refuses, with a one-line FormatError naming the file: what is not a regular file,
files over :data:`~core.files.MAX_JSON_BYTES`, text that is not UTF-8, invalid JSON, nesting
deeper than :data:`MAX_DEPTH`, ``NaN``/``Infinity`` literals, numbers that are not finite as
floats (``1e400``) and integers of more than :data:`MAX_INT_DIGITS` digits.
"""

from __future__ import annotations

import json
import math
from pathlib import Path
from typing import Any

from .errors import FormatError
from .files import MAX_JSON_BYTES, atomic_write, excerpt, read_bounded

__all__ = ["MAX_DEPTH", "MAX_INT_DIGITS", "JsonValueError", "parse_json", "read_json_file",
           "write_json_atomic"]

#: deepest nesting of arrays/objects accepted (a session is about 6 deep)
MAX_DEPTH = 64
#: longest integer accepted, in digits (a random seed has at most 20)
MAX_INT_DIGITS = 40


class JsonValueError(ValueError):
    """JSON that parses but holds what coartic refuses (a non-finite number, deep nesting)."""


def _constant(name: str) -> Any:
    raise JsonValueError(f"{name} is not a number coartic accepts (only finite numbers)")


def _float(text: str) -> float:
    v = float(text)
    if not math.isfinite(v):
        raise JsonValueError(f"the number {excerpt(text, 16)} is too large (not finite)")
    return v


def _int(text: str) -> int:
    digits = len(text.lstrip("-"))
    if digits > MAX_INT_DIGITS:
        raise JsonValueError(f"an integer of {digits} digits is too long (at most "
                             f"{MAX_INT_DIGITS})")
    return int(text)


def _too_deep(value: Any) -> bool:
    """Whether parsed JSON nests containers more than MAX_DEPTH levels deep."""
    stack = [(value, 1)]
    while stack:
        v, depth = stack.pop()
        if not isinstance(v, (dict, list)):
            continue
        if depth > MAX_DEPTH:
            return True
        children = v.values() if isinstance(v, dict) else v
        stack.extend((c, depth + 1) for c in children if isinstance(c, (dict, list)))
    return False


def _depth_ok(text: str) -> None:
    """Refuse text nesting deeper than MAX_DEPTH (a character scan: for text the parser
    could not take, so that too deep nesting is what is reported)."""
    if text.count("[") + text.count("{") <= MAX_DEPTH:
        return
    depth = 0
    in_str = esc = False
    for c in text:
        if in_str:
            if esc:
                esc = False
            elif c == "\\":
                esc = True
            elif c == '"':
                in_str = False
        elif c == '"':
            in_str = True
        elif c in "[{":
            depth += 1
            if depth > MAX_DEPTH:
                raise JsonValueError(f"nested more than {MAX_DEPTH} levels deep")
        elif c in "]}":
            depth -= 1


def parse_json(text: str | bytes) -> Any:
    """Parse JSON text with the limits above; ValueError (JsonValueError or
    json.JSONDecodeError) says what is wrong."""
    if isinstance(text, bytes):
        text = text.decode("utf-8-sig")
    try:
        value = json.loads(text, parse_constant=_constant, parse_float=_float,
                           parse_int=_int)
    except RecursionError:
        _depth_ok(text)
        raise JsonValueError("nested too deeply") from None
    except ValueError:
        _depth_ok(text)  # too deep nesting is reported first, whatever else is wrong
        raise
    if _too_deep(value):
        raise JsonValueError(f"nested more than {MAX_DEPTH} levels deep")
    return value


def read_json_file(path: str | Path, what: str) -> Any:
    """The parsed JSON of ``path``; FormatError naming the file and the problem (``what`` is
    the kind of file, for the message: "preset", "session")."""
    data = read_bounded(path, MAX_JSON_BYTES, f"{what} file")
    if data.startswith(b"\xef\xbb\xbf"):
        data = data[3:]
    try:
        text = data.decode("utf-8")
    except UnicodeDecodeError as exc:
        raise FormatError(f"the {what} is not UTF-8 text (byte 0x{data[exc.start]:02x} at "
                          f"offset {exc.start}); save it as UTF-8", path) from None
    try:
        return parse_json(text)
    except json.JSONDecodeError as exc:
        raise FormatError(f"the {what} is not valid JSON (line {exc.lineno}: {exc.msg})",
                          path) from None
    except JsonValueError as exc:
        raise FormatError(f"the {what} is refused: {exc}", path) from None


def write_json_atomic(path: str | Path, data: Any, *, make_folders: bool = True) -> None:
    """Write JSON so that a crash never leaves a half-written file: temp file, fsync, rename.
    A non-finite number is refused (ValueError) before anything is written; ``make_folders``:
    create a missing folder (else UserError)."""
    text = json.dumps(data, indent=2, sort_keys=False, allow_nan=False) + "\n"
    with atomic_write(path, "w", make_folders=make_folders) as fh:
        fh.write(text)
