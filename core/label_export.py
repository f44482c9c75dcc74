"""Labels out: a recording's tiers as a Praat TextGrid (praatio, a phone and a word tier) or
a ``.lab`` file (``start end label`` lines in seconds, the phones; MOCHA's form), which
:func:`core.loaders.labelfiles.read_labels` reads back."""

from __future__ import annotations

import os
import tempfile
from pathlib import Path

from .errors import UserError
from .files import os_reason, write_atomic
from .label_edits import PHONES, WORDS, Tiers

#: the kinds of label file written, by suffix (compared without case)
LABEL_KINDS = {".textgrid": "TextGrid", ".lab": "lab"}


def label_kind(path: str | Path) -> str:
    """``"TextGrid"`` or ``"lab"``, from the file name's suffix; UserError for another."""
    kind = LABEL_KINDS.get(Path(path).suffix.lower())
    if kind is None:
        raise UserError("labels are written as a TextGrid (.TextGrid) or a .lab file; "
                        f"the name ends in {Path(path).suffix or 'no suffix'}", path)
    return kind


def lab_text(tiers: Tiers) -> str:
    """The phones as ``start end label`` lines (s)."""
    return "".join(f"{s.start:.6f} {s.end:.6f} {s.label}\n".replace(" \n", "\n")
                   for s in tiers.phones)


def textgrid_text(tiers: Tiers) -> str:
    """A long-form TextGrid with the interval tiers ``phones`` and ``words`` over the
    signal's span (the gaps between words as empty intervals)."""
    from praatio import textgrid

    tg = textgrid.Textgrid(minTimestamp=tiers.start, maxTimestamp=tiers.end)
    for name in (PHONES, WORDS):
        entries = [(s.start, s.end, s.label) for s in tiers.tier(name)]
        tg.addTier(textgrid.IntervalTier(name, entries, tiers.start, tiers.end))
    fd, tmp = tempfile.mkstemp(suffix=".TextGrid")
    os.close(fd)
    try:
        tg.save(tmp, format="long_textgrid", includeBlankSpaces=True,
                reportingMode="silence")
        return Path(tmp).read_text(encoding="utf-8")
    finally:
        os.unlink(tmp)


def write_labels(path: str | Path, tiers: Tiers) -> str:
    """Write ``tiers`` to ``path`` as the suffix says (:func:`label_kind`), atomically;
    UserError naming the file when it cannot be written. Returns the kind written."""
    kind = label_kind(path)
    text = textgrid_text(tiers) if kind == "TextGrid" else lab_text(tiers)
    try:
        write_atomic(path, text.encode("utf-8"))
    except OSError as exc:
        raise UserError(f"cannot write the labels ({os_reason(exc)})", path) from None
    return kind
