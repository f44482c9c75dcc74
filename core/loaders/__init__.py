"""Read recordings from every source into one :class:`~core.recording.Recording`.

``load_recording(path)`` chooses the reader by the file's content (not only its extension),
maps sensors to channels with the source's built-in mapping (or the one given), reads a
labels file beside the recording when it has none inside, checks the labels against the
signal and computes the rest values. Anything it cannot read raises
:class:`~core.errors.FormatError` (a :class:`~core.errors.UserError`) whose one-line message
names the file and the problem.

Formats (``Recording.format``): ``mview`` (MATLAB struct .mat), ``emu`` (EMU bundle .json),
``mocha-ascii`` (MOCHA .ema as text), ``est`` (EST track, ascii or binary), ``ag50x``
(Carstens .pos), ``c3d`` (motion capture), ``csv`` (CSV/TSV with a header).
"""

from __future__ import annotations

import re
from collections.abc import Callable, Mapping
from pathlib import Path
from typing import Any

import numpy as np

from ..errors import FormatError, UserError
from ..files import check_regular, excerpt, open_regular, os_reason
from ..labels import LabelMap
from ..mapping import BUILTIN_MAPPINGS, ChannelMapping, resolve_mapping
from ..recording import Recording, Segment, is_rest
from . import ag50x, c3d, delimited, emu, est, mview
from ._common import RawRecording, blank_zero_padding, check_segments, fail, mono_float32
from .labelfiles import LabelSet, find_sidecar, read_labels

__all__ = [
    "FORMATS", "FormatInfo", "LabelSet", "detect_format", "load_recording", "read_labels",
    "find_sidecar", "BUILTIN_MAPPINGS",
]

Reader = Callable[..., RawRecording]


class FormatInfo:
    def __init__(self, name: str, description: str, reader: Reader):
        self.name, self.description, self.reader = name, description, reader

    def __repr__(self) -> str:
        return f"FormatInfo({self.name!r})"


#: Supported formats by name.
FORMATS: dict[str, FormatInfo] = {f.name: f for f in (
    FormatInfo(mview.FORMAT, mview.DESCRIPTION, mview.read),
    FormatInfo(emu.FORMAT, emu.DESCRIPTION, emu.read),
    FormatInfo(est.FORMAT_MOCHA, est.DESCRIPTION_MOCHA, est.read_mocha_ascii),
    FormatInfo(est.FORMAT_EST, est.DESCRIPTION_EST, est.read_est),
    FormatInfo(ag50x.FORMAT, ag50x.DESCRIPTION, ag50x.read),
    FormatInfo(c3d.FORMAT, c3d.DESCRIPTION, c3d.read),
    FormatInfo(delimited.FORMAT, delimited.DESCRIPTION, delimited.read),
)}

_AUDIO_SUFFIXES = (".wav", ".flac")
_KNOWN = "MVIEW .mat, EMU _bndl.json, MOCHA .ema, EST track, AG50x .pos, C3D, CSV/TSV"


def _head_text(head: bytes) -> str | None:
    if head.startswith((b"\xff\xfe", b"\xfe\xff")):
        return None
    for cut in range(4):  # the head may end inside a UTF-8 sequence
        try:
            return head[: len(head) - cut].decode("utf-8-sig")
        except UnicodeDecodeError:
            continue
    return None


#: a control character no text table has (any below a space but tab, newline, form feed
#: and carriage return)
_CONTROL = re.compile(r"[\x00-\x08\x0b\x0e-\x1f]")


def detect_format(path: str | Path) -> str:
    """The format name of a recording file, from its content (FormatError if unknown)."""
    path = Path(path)
    with open_regular(path, "recording file") as (fh, _size):
        try:
            head = fh.read(8192)
        except OSError as exc:
            raise UserError(f"cannot read the file ({os_reason(exc)})", path) from None
    if not head.strip():
        raise FormatError("empty file", path)
    if mview.sniff(head):
        return mview.FORMAT
    if ag50x.sniff(head):
        return ag50x.FORMAT
    if est.sniff(head):
        return est.FORMAT_EST
    if head.startswith(b"EST_File"):
        kind = head.split(b"\n", 1)[0]
        raise FormatError(f"an EST file but not a track ({excerpt(kind)})", path)
    if head.startswith(b"SSFF -- (c) SHLRC"):
        raise FormatError("a single SSFF track: open the EMU bundle (_bndl.json) it belongs "
                          "to", path)
    if head.startswith(b"RIFF") or head.startswith(b"fLaC") or head.startswith(b"OggS"):
        raise FormatError("an audio file, not a recording of movements (put it beside the "
                          "recording with the same name)", path)
    if c3d.sniff(head) and len(head) >= 4 and path.suffix.lower() == ".c3d":
        return c3d.FORMAT
    if c3d.sniff(head) and len(head) >= 516:
        pstart = (head[0] - 1) * 512
        if pstart + 4 <= len(head) and head[pstart + 3] in (84, 85, 86):
            return c3d.FORMAT
    text = _head_text(head)
    if text is None or _CONTROL.search(text, 0, 4096):
        raise FormatError(f"not a recording format coartic reads ({_KNOWN})", path)
    stripped = text.lstrip()
    if stripped.startswith("{"):
        if emu.sniff_json(text):
            return emu.FORMAT
        if '"ssffTrackDefinitions"' in text or '"levelDefinitions"' in text:
            raise FormatError("an EMU database config: open a bundle (_bndl.json) of that "
                              "database", path)
        if '"coartic-labels"' in text:
            raise FormatError("a labels file, not a recording (give it as the labels of one)",
                              path)
        if '"coartic-mapping"' in text:
            raise FormatError("a channel mapping, not a recording", path)
        raise FormatError("JSON, but not an EMU bundle (needs ssffFiles, mediaFile and "
                          "annotation)", path)
    if stripped.startswith('File type = "ooTextFile"'):
        raise FormatError("a Praat TextGrid (labels), not a recording: give it as the labels "
                          "of a recording", path)
    lines = [ln for ln in stripped.splitlines() if ln.strip() and not ln.lstrip().startswith("#")]
    if not lines:
        raise FormatError("no data (only comments)", path)
    first = lines[0]
    if est.looks_numeric(first):
        return est.FORMAT_MOCHA
    parts = first.split()
    if len(parts) >= 3 and est.looks_numeric(" ".join(parts[:2])):
        raise FormatError("a label file (.lab: start end label), not a recording", path)
    if delimited.sniff(lines):
        return delimited.FORMAT
    raise FormatError(f"not a recording format coartic reads ({_KNOWN}); a CSV/TSV table "
                      "needs a header row and numeric rows", path)


def _labels_into(raw: RawRecording, labels: LabelSet) -> None:
    if labels.phones is not None:
        raw.phones = labels.phones
    if labels.words is not None:
        raw.words = labels.words


def _audio_beside(path: Path, raw: RawRecording) -> None:
    import soundfile

    stem = path.with_suffix("")
    for suffix in _AUDIO_SUFFIXES:
        cand = stem.with_suffix(suffix)
        try:
            found = cand.is_file() and cand != path
        except OSError:
            found = False
        if found:
            try:
                a, sr = soundfile.read(str(cand), dtype="float32", always_2d=True)
            except (soundfile.LibsndfileError, RuntimeError, OSError) as exc:
                raw.warnings.append(f"audio {cand.name} cannot be read ({exc}); no audio")
                return
            raw.audio, raw.audio_rate = mono_float32(a), float(sr)
            raw.meta["audio"] = cand.name
            return


#: a speech phone longer than this (s) is reported: no speech sound lasts that long, so the
#: segment most likely takes in a pause or a hesitation that the labels do not mark (its
#: target is then held through the pause, and the fit bends the phoneme to match the pause)
LONG_PHONE_S = 0.8


def _long_phone_notes(label_map: LabelMap, phones: list[Segment]) -> list[str]:
    """One warning naming the speech phones longer than :data:`LONG_PHONE_S`."""
    long = [p for p in phones if p.duration > LONG_PHONE_S and not is_rest(p.label, label_map)]
    if not long:
        return []
    shown = ", ".join(f"{excerpt(p.label)} {p.start:.3f}-{p.end:.3f} s ({p.duration:.2f} s)"
                      for p in long[:5])
    more = f" and {len(long) - 5} more" if len(long) > 5 else ""
    return [f"{len(long)} phone(s) longer than {LONG_PHONE_S:g} s: {shown}{more}; such a "
            "segment probably includes a pause the labels do not mark (the model holds the "
            "phone's target through it); consider marking the pause"]


def _label_notes(label_map: LabelMap, labels: list[str]) -> list[str]:
    """One warning for the phone labels the label map does not know, one for those that
    ``auto`` reads differently from the alphabet the labels appear to be in."""
    notes = []
    unknown = label_map.unknown(labels)
    if unknown:
        notes.append(f"phone label(s) {', '.join(repr(u) for u in unknown)} name no model "
                     f"phoneme (label map alphabet {label_map.alphabet}); they take the "
                     "preset's entry of that exact name, else its defaults")
    alphabet, differ = label_map.misread(labels)
    if differ:
        shown = ", ".join(f"{s!r} as {label_map(s)} (in {alphabet}: "
                          f"{LabelMap(strip_stress=label_map.strip_stress, alphabet=alphabet)(s)})"
                          for s in differ)
        notes.append(f"the phone labels look like {alphabet}, but the label map (alphabet "
                     f"auto) reads {shown}; set the label map's alphabet to {alphabet} or "
                     "group these labels")
    return notes


def load_recording(
    path: str | Path,
    *,
    format: str | None = None,
    mapping: ChannelMapping | Mapping[str, Any] | str | None = None,
    labels: str | Path | None = None,
    label_map: LabelMap | None = None,
    rate: float | None = None,
) -> Recording:
    """Read one recording.

    ``format``: a name from :data:`FORMATS` (default: detected from the content).
    ``mapping``: a :class:`ChannelMapping`, its JSON form or a built-in name (default: the
    source's built-in mapping). ``labels``: a TextGrid, .lab or .labels.json file whose
    tiers replace the recording's own (default: the recording's labels, else a labels file
    beside it with the same stem). ``label_map``: finds the rest segments for the default
    rest values, and the phone labels it does not know (one warning naming them).
    ``rate``: the sampling rate of a CSV table without a time column (Hz).
    """
    path = Path(path)
    st = check_regular(path, "recording file")
    if format is not None and format not in FORMATS:
        raise UserError(f"unknown format {excerpt(format)} (formats: {', '.join(FORMATS)})",
                        path)
    if st.st_size == 0:
        raise FormatError("empty file", path)
    fmt = format or detect_format(path)
    try:
        raw = FORMATS[fmt].reader(path, rate=rate)
    except UserError:
        raise
    except MemoryError:
        raise fail(path, f"too large to read as {fmt}") from None
    except OSError as exc:
        raise fail(path, f"cannot read as {fmt} ({os_reason(exc)})") from None
    except Exception as exc:  # a reader bug or a damaged file we did not foresee
        msg = str(exc).splitlines()[0] if str(exc) else ""
        raise fail(path, f"cannot read as {fmt} ({type(exc).__name__}"
                   f"{': ' + excerpt(msg, 60) if msg else ''})") from None
    notes, dropped = blank_zero_padding(raw)
    raw.warnings.extend(notes)
    if dropped:
        raw.meta["unused_sensors"] = ", ".join(dropped)
    if not raw.sensors:
        raise fail(path, "every sensor is zero throughout (nothing was recorded)")
    lengths = {a.shape[0] for a in raw.sensors.values()}
    if len(lengths) != 1 or 0 in lengths:
        raise fail(path, "sensors have different numbers of frames (or none)")
    labels_path = raw.labels_path
    if labels is not None:
        labels_path = Path(labels)
        _labels_into(raw, read_labels(labels_path))
    elif not raw.phones and not raw.words:
        side = find_sidecar(path)
        if side is not None:
            labels_path = side
            _labels_into(raw, read_labels(side))
    if raw.audio is None:
        _audio_beside(path, raw)
    n = raw.n_frames
    start, end = raw.t0, raw.t0 + n / raw.rate
    phones, words = [], []
    label_file = labels_path if labels_path is not None else path
    for kind, segs in (("phone", raw.phones), ("word", raw.words)):
        if not segs:
            continue
        checked, warns = check_segments(label_file, list(segs), start, end, kind)
        raw.warnings.extend(f"{label_file.name}: {w}" if label_file != path else w
                            for w in warns)
        (phones if kind == "phone" else words).extend(checked)
    raw.warnings.extend(f"{label_file.name}: {w}" for w in [
        *_label_notes(label_map or LabelMap(), [s.label for s in phones]),
        *_long_phone_notes(label_map or LabelMap(), phones)])
    try:
        mp = resolve_mapping(mapping if mapping is not None else raw.mapping, raw.source)
    except ValueError as exc:
        raise UserError(f"channel mapping: {exc}", path) from None
    channels, mwarn = mp.apply(raw.sensors, raw.axes)
    if not channels:
        mwarn.append(f"mapping '{mp.name}' gives no channel for these sensors "
                     f"({', '.join(raw.sensors)}); choose or edit a mapping")
    return Recording(
        path=path, format=fmt, rate=raw.rate, t0=raw.t0, channels=channels,
        units={c: "mm" for c in channels}, phones=phones, words=words,
        audio=raw.audio, audio_rate=raw.audio_rate,
        sensors={k: np.asarray(v, dtype=np.float64) for k, v in raw.sensors.items()},
        sensor_axes=dict(raw.axes), mapping=mp, label_map=label_map,
        labels_path=labels_path, source=raw.source, meta=dict(raw.meta),
        load_warnings=list(raw.warnings), mapping_warnings=mwarn,
    )


def describe_format(name: str) -> str:
    info = FORMATS.get(name)
    return info.description if info else name


__all__ += ["Segment", "Recording", "describe_format"]
