"""Numeric tables as text, built by array operations rather than row by row.

A table is a row pattern of cells: constant text (separators, fixed values), fixed-point
numbers (``"%.6f"``) and integers (``"%d"``, ``"%02d"``). :func:`table_text` writes every
cell of a block of rows at once: each value's integer part is looked up, sign included, in
a table of right-aligned 8-byte words, its fraction in a table of ``.dddddd`` words, the
words of a row laid side by side and the NUL padding dropped. The text is what ``%``
formatting of each row gives, byte for byte, at a fraction of its cost; values it cannot lay
out exactly (not finite, beyond seven integer digits, more than six decimals) take the ``%``
path.
"""

from __future__ import annotations

import os
from collections.abc import Sequence
from concurrent.futures import ThreadPoolExecutor
from dataclasses import dataclass
from functools import lru_cache

import numpy as np

__all__ = ["Const", "Fixed", "Int", "table_text"]

#: rows laid out at once (bounds the word matrices to a few tens of MB per worker)
_ROWS_PER_BLOCK = 65536
#: blocks laid out at once, each by its own thread (each holds its block's word matrices)
_WORKERS = 2
#: the largest magnitude whose scaled integer is exact in float64
_EXACT = 2.0 ** 52
#: the largest integer part laid out in a word (beyond: ``%``)
_MAX_TABLED = 10 ** 7 - 1
#: integer parts of up to this many digits are looked up in a table of their words
_TABLED_DIGITS = 5


@dataclass(frozen=True)
class Const:
    """The same text in every row."""

    text: str


@dataclass(frozen=True)
class Fixed:
    """``"%.{decimals}f"`` of each value (what ``np.round(v, decimals)`` formats to), a
    negative zero written without its sign."""

    values: np.ndarray
    decimals: int = 6


@dataclass(frozen=True)
class Int:
    """``"%0{width}d"`` of each integer value (``width`` 0: ``"%d"``)."""

    values: np.ndarray
    width: int = 0


Cell = Const | Fixed | Int


def _digit_rows(values: np.ndarray, ndig: int) -> np.ndarray:
    """(len(values), ndig) ASCII digits of the non-negative integers, zero-padded."""
    out = np.empty((values.size, ndig), dtype=np.uint8)
    a = values.astype(np.int64)
    for j in range(ndig - 1, -1, -1):
        a, r = np.divmod(a, 10)
        out[:, j] = r + 48
    return out


def _words(chars: np.ndarray) -> np.ndarray:
    """(rows, 8) bytes as one 8-byte word per row (the bytes stay in their order)."""
    return np.ascontiguousarray(chars).view(np.uint64)[:, 0]


def _int_words(v: np.ndarray, neg: np.ndarray, width: int) -> np.ndarray:
    """The text of each integer ``v`` >= 0 (``-`` first where ``neg``), zero-padded to
    ``width`` digits, right-aligned in an 8-byte word (NULs before it)."""
    nd = np.ones(v.size, dtype=np.int64)
    p = 10
    top = int(v.max()) if v.size else 0
    while p <= top:
        nd += v >= p
        p *= 10
    nd = np.maximum(nd, width)
    chars = _digit_rows(v, 8)
    chars[np.arange(8)[None, :] < (8 - nd)[:, None]] = 0
    chars[np.flatnonzero(neg), 7 - nd[neg]] = 45  # "-" just before the first digit
    return _words(chars)


@lru_cache(maxsize=16)
def _int_table(digits: int, width: int) -> np.ndarray:
    """:func:`_int_words` of 0 .. 10^digits - 1, then of the same numbers negative."""
    v = np.arange(10 ** digits)
    table = _int_words(np.concatenate([v, v]), np.arange(2 * v.size) >= v.size, width)
    table.setflags(write=False)
    return table


@lru_cache(maxsize=4)
def _fraction_words(decimals: int) -> np.ndarray:
    """Word f: "." and the ``decimals`` digits of f (0 <= f < 10 ** decimals), NULs after."""
    chars = np.zeros((10 ** decimals, 8), dtype=np.uint8)
    chars[:, 0] = 46  # "."
    lo = min(decimals, 3)  # the last three digits cycle under the first ones
    hi = decimals - lo
    chars[:, 1:1 + hi] = np.repeat(_digit_rows(np.arange(10 ** hi), hi), 10 ** lo, axis=0)
    chars[:, 1 + hi:1 + decimals] = np.tile(_digit_rows(np.arange(10 ** lo), lo),
                                            (10 ** hi, 1))
    table = _words(chars)
    table.setflags(write=False)
    return table


def _text_words(text: bytes, at: int = 0) -> np.ndarray:
    """``text`` placed from byte ``at`` in NUL-padded 8-byte words."""
    chars = np.zeros(8 * -(-(at + len(text)) // 8), dtype=np.uint8)
    chars[at:at + len(text)] = np.frombuffer(text, dtype=np.uint8)
    return chars.view(np.uint64)


class _NotExact(Exception):
    """Values the words cannot write exactly as ``%`` does."""


def _cell_words(cell: Fixed | Int, rows: slice, head: bytes, tail: bytes) -> list[np.ndarray]:
    """Word columns of one cell over ``rows``, NUL where a narrower value leaves room.
    ``head`` (a short text before the value) shares the integer part's word where the
    digits leave room for it; ``tail`` (after a fraction's digits) the fraction's word."""
    v = np.asarray(cell.values)[rows]
    decimals = cell.decimals if isinstance(cell, Fixed) else 0
    if isinstance(cell, Int):
        if v.dtype.kind not in "iu" or cell.width > 7 or (cell.width and v.size
                                                           and v.min() < 0):
            raise _NotExact  # "%02d" pads a negative number's sign into its width
        m = v.astype(np.int64)
    else:
        v = np.asarray(v, dtype=float)
        if not 0 <= decimals <= 6 or not np.all(np.isfinite(v)) or (
                v.size and np.abs(v).max() * 10.0 ** decimals >= _EXACT):
            raise _NotExact
        m = np.rint(v * 10.0 ** decimals).astype(np.int64)  # np.round(v, decimals) x 10^d
    whole, frac = np.divmod(np.abs(m), 10 ** decimals)
    top = int(whole.max()) if whole.size else 0
    if top > _MAX_TABLED:
        raise _NotExact
    width = cell.width if isinstance(cell, Int) else 0
    digits = len(str(top))
    if digits <= _TABLED_DIGITS:  # looked up: -0.5 has the integer part 0, negative
        ints = np.take(_int_table(digits, width), whole + (m < 0) * 10 ** digits)
    else:
        ints = _int_words(whole, m < 0, width)
    out = []
    if head:
        room = 7 - max(len(str(top)), width)  # bytes before the sign and the digits
        if len(head) <= room:
            ints |= _text_words(head)[0]
        else:
            n = rows.stop - rows.start
            out += [np.broadcast_to(w, (n,)) for w in _text_words(head)]
    out.append(ints)
    if decimals:
        out.append(np.take(_fraction_words(decimals), frac) | _text_words(tail, 1 + decimals))
    return out


def _merged(cells: Sequence[Cell]) -> list[Cell]:
    """The cells with runs of constant text joined into one."""
    out: list[Cell] = []
    for c in cells:
        if isinstance(c, Const) and out and isinstance(out[-1], Const):
            out[-1] = Const(out[-1].text + c.text)
        elif not (isinstance(c, Const) and not c.text):
            out.append(c)
    return out


def _block_words(cells: Sequence[Cell], rows: slice) -> list[np.ndarray]:
    n = rows.stop - rows.start
    columns: list[np.ndarray] = []
    head = b""
    i = 0
    while i < len(cells):
        c = cells[i]
        nxt = cells[i + 1] if i + 1 < len(cells) else None
        if isinstance(c, Const):
            text = c.text.encode("ascii")
            if nxt is not None and len(text) <= 6:
                head = text  # shares the next value's first word if it fits
            else:
                columns += [np.broadcast_to(w, (n,)) for w in _text_words(text)]
            i += 1
            continue
        tail = b""
        if (isinstance(c, Fixed) and c.decimals > 0 and isinstance(nxt, Const)
                and len(nxt.text) <= 7 - c.decimals):
            tail = nxt.text.encode("ascii")
            i += 1
        columns += _cell_words(c, rows, head, tail)
        head = b""
        i += 1
    return columns


def _percent_text(cells: Sequence[Cell], n: int) -> str:
    """The same text by ``%`` formatting of one tuple of every value."""
    fmt = "".join(c.text.replace("%", "%%") if isinstance(c, Const)
                  else f"%.{c.decimals}f" if isinstance(c, Fixed)
                  else f"%0{c.width}d" if c.width else "%d" for c in cells)
    cols = []
    for c in cells:
        if isinstance(c, Fixed):
            cols.append(np.round(np.asarray(c.values, dtype=float), c.decimals) + 0.0)
        elif isinstance(c, Int):
            cols.append(np.asarray(c.values))
    if not cols or not n:
        return fmt * n
    return (fmt * n) % tuple(np.column_stack(cols).ravel().tolist())


def _rows_of(cell: Cell, rows: slice) -> Cell:
    if isinstance(cell, Fixed):
        return Fixed(np.asarray(cell.values)[rows], cell.decimals)
    if isinstance(cell, Int):
        return Int(np.asarray(cell.values)[rows], cell.width)
    return cell


def table_text(cells: Sequence[Cell], n_rows: int) -> str:
    """The ``n_rows`` rows of ``cells`` (each cell's values one per row), concatenated: the
    text ``%`` formatting gives, row by row (end rows with a ``Const("\\n")``)."""
    if any(isinstance(c, Const) and "\0" in c.text for c in cells):
        return _percent_text(cells, n_rows)  # a NUL in the text would be taken for room
    cells = _merged(cells)

    def block(a: int) -> bytes:
        rows = slice(a, min(n_rows, a + _ROWS_PER_BLOCK))
        try:
            columns = _block_words(cells, rows)
        except _NotExact:
            sub = [_rows_of(c, rows) for c in cells]
            return _percent_text(sub, rows.stop - rows.start).encode("ascii")
        chars = np.stack(columns, axis=1).view(np.uint8).ravel()
        return chars[chars != 0].tobytes()

    starts = range(0, n_rows, _ROWS_PER_BLOCK)
    workers = min(len(starts), _WORKERS, os.cpu_count() or 1)
    if workers > 1:  # the blocks are independent, and numpy works outside the GIL
        with ThreadPoolExecutor(workers) as pool:
            parts = list(pool.map(block, starts))
    else:
        parts = [block(a) for a in starts]
    return b"".join(parts).decode("ascii")
