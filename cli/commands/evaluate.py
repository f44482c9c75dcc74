"""How well a preset predicts recordings it was not fitted on: per channel RMSE and MAE (mm),
Pearson r, the RMSE of the constant rest baseline, and the errors after the least-squares
offset and gain that map the model onto the data (the preset frozen).

Each recording is compared with the model's trajectory plus that recording's own rest values
(the median over its rest segments), over its finite samples. A speaker profile in the
preset is applied; the adapted offset and gain are then on top of it. ``--speaker NAME``
applies that speaker's profile of the preset instead (the speakers a fit saw), with the
speaker's rest, estimated over all their fitted recordings, in place of each recording's
own. ``--session S`` evaluates the session's recordings as it holds them (its edited
labels, mappings, rest values and low-pass filter), under its preset unless ``--preset`` is
given. ``--lowpass HZ [--order N]`` compares with the data through a zero-phase Butterworth
low-pass (:mod:`core.conditioning`; with ``--session``, in place of the session's filter);
the table's first line (``data: raw`` or ``data: filtered 12 Hz, order 4``) and the JSON's
``"data"`` say which. Channels default to those both the preset and the recording have. The
text table ends with a pooled row per channel: the figures over the frames of all recordings
together (one offset and gain for all, as ``coartic adapt`` fits them). With ``--json``
prints one JSON
object:
``{"recordings": [{"path": ..., "channels": {"LO": {"rmse_mm", "mae_mm", "n", "corr",
"baseline_rmse_mm", "adapted": {"rmse_mm", "mae_mm", "offset_mm", "gain"}}}}],
"pooled": {"LO": {...}}, "data": "raw"}``, plus ``"speaker"`` (the preset's profile) when it
has one.

``--workers N`` compares the recordings on a local Dask cluster of N processes,
``--scheduler ADDRESS`` on an existing one (the same figures). Progress (a bar on stderr:
recordings done, rate, ETA) shows when stderr is a terminal, or always with ``--progress``.
"""

from __future__ import annotations

import argparse
import json
import math
import sys
from collections.abc import Callable, Sequence
from dataclasses import dataclass
from functools import partial
from typing import TYPE_CHECKING, Any

from cli import running
from core.conditioning import LowPass, data_text, filtered_recording
from core.errors import UserError
from core.metrics import ChannelSamples, ErrorStats, channel_samples, pooled_figures
from core.params import CHANNELS
from core.preset import Preset
from core.recording import Recording

if TYPE_CHECKING:
    from core.parallel import Mapper

NAME = "evaluate"
HELP = "per-channel RMSE, MAE, r, rest baseline and adapted errors (mm) of a preset"


def add_arguments(parser: argparse.ArgumentParser) -> None:
    parser.add_argument("--preset", metavar="PRESET",
                        help="the preset (.json); default with --session: the session's")
    parser.add_argument("recordings", nargs="*", metavar="RECORDING", help="recording files")
    parser.add_argument("--session", metavar="SESSION",
                        help="evaluate this session's recordings as it holds them (with its "
                             "edited labels, mappings and rest values), instead of files")
    parser.add_argument("--channels", nargs="+", metavar="CH",
                        help=f"channels to compare (known: {' '.join(CHANNELS)})")
    parser.add_argument("--speaker", metavar="NAME",
                        help="apply this speaker's profile of the preset (its offset and gain, "
                             "and its rest instead of each recording's own)")
    parser.add_argument("--lowpass", type=float, metavar="HZ",
                        help="compare with the data through a zero-phase Butterworth "
                             "low-pass of this cutoff (default: the raw data)")
    parser.add_argument("--order", type=int, metavar="N",
                        help="the low-pass filter's order (default 4; with --lowpass)")
    parser.add_argument("--json", action="store_true", help="print one JSON object only")
    running.add_arguments(parser, "the recordings' comparisons")


def lowpass_arg(args: argparse.Namespace) -> LowPass | None:
    """The filter ``--lowpass HZ --order N`` asks for (None without ``--lowpass``);
    UserError for a cutoff or an order out of range."""
    if args.lowpass is None:
        if args.order is not None:
            raise UserError("--order is the order of the --lowpass filter: give --lowpass HZ")
        return None
    try:
        return LowPass(args.lowpass, 4 if args.order is None else args.order)
    except ValueError as exc:
        raise UserError(f"--lowpass/--order: {exc}") from None


def speaker_preset(preset: Preset, name: str | None, where: str) -> Preset:
    """``preset`` with speaker ``name``'s profile applied (itself when ``name`` is None);
    UserError naming the preset when it has no such profile."""
    if name is None:
        return preset
    try:
        return preset.for_speaker(name)
    except KeyError as exc:
        raise UserError(str(exc.args[0]), where) from None


@dataclass
class Compared:
    """One recording under a preset: its path and, per compared channel, its samples."""

    path: str
    samples: dict[str, ChannelSamples]


def check_channels(channels: Sequence[str] | None) -> None:
    bad = [c for c in channels or () if c not in CHANNELS]
    if bad:
        raise UserError(f"unknown channel {bad[0]!r} (known: {', '.join(CHANNELS)})")


def compare(preset: Preset, paths: Sequence[str], channels: Sequence[str] | None,
            notes: list[str], lowpass: LowPass | None = None, mapper: Mapper | None = None,
            done: Callable[[int, int], Any] | None = None) -> list[Compared]:
    """Load each recording file (under the preset's label map) and compare it
    (:func:`compare_one`), filtered with ``lowpass`` if given; what is odd goes to
    ``notes``. ``mapper`` (:mod:`core.parallel`): where the recordings are compared
    (default: here, in turn); ``done(n, total)`` after each."""
    from core.parallel import InProcess

    found = (mapper or InProcess()).map(partial(compare_file, preset, channels, lowpass),
                                        [str(p) for p in paths], done)
    return _gathered(found, notes)


def compare_file(preset: Preset, channels: Sequence[str] | None, lowpass: LowPass | None,
                 path: str) -> tuple[Compared, list[str]]:
    """One recording file of :func:`compare`, read where the task runs, and its notes."""
    from core.loaders import load_recording

    rec = load_recording(path, label_map=preset.label_map)
    return compare_one(preset, channels, lowpass, (path, rec))


def session_recordings(path: str) -> tuple[Any, list[tuple[str, Recording]], list[str]]:
    """A session file, its recordings as it holds them (named by their ids; those with data
    and phones, :func:`core.recording_refs.takes_part`) and one message per recording it
    could not load or leaves out."""
    from core.recording_refs import takes_part
    from core.session import Session

    session = Session.load(path)
    pairs, problems = session.load_all()
    named = [(ref.id, rec) for ref, rec in pairs if takes_part(rec)]
    problems += [f"{ref.id}: no phone labels or no data; left out" for ref, rec in pairs
                 if not takes_part(rec)]
    return session, named, problems


def compare_recordings(preset: Preset, named: Sequence[tuple[str, Recording]],
                       channels: Sequence[str] | None, notes: list[str],
                       lowpass: LowPass | None = None, mapper: Mapper | None = None,
                       done: Callable[[int, int], Any] | None = None) -> list[Compared]:
    """:func:`compare_one` of each named recording (already loaded); as :func:`compare`."""
    from core.parallel import InProcess

    found = (mapper or InProcess()).map(partial(compare_one, preset, channels, lowpass),
                                        list(named), done)
    return _gathered(found, notes)


def _gathered(found: Sequence[tuple[Compared, list[str]]], notes: list[str]
              ) -> list[Compared]:
    out = []
    for one, said in found:
        out.append(one)
        notes.extend(said)
    return out


def compare_one(preset: Preset, channels: Sequence[str] | None, lowpass: LowPass | None,
                named: tuple[str, Recording]) -> tuple[Compared, list[str]]:
    """Per channel of one named recording (filtered with ``lowpass`` if given: UserError
    naming the recording when the cutoff is not below its Nyquist frequency), the data and
    the model's ``rest + trajectory``, and the notes on what is odd. Channels: those given,
    else every channel both the preset and the recording have."""
    path, rec = named
    in_preset = {c for chs in preset.phonemes.values() for c in chs}
    rest = {c: p.rest_mm for c, p in preset.speaker.items() if p.rest_mm is not None}
    notes: list[str] = []
    if lowpass is not None:
        try:
            rec = filtered_recording(rec, lowpass)
        except ValueError as exc:
            raise UserError(str(exc), path) from None
        notes.extend(f"{path}: {w}" for w in rec.load_warnings
                     if w.startswith(lowpass.describe()))
    if rest:  # the speaker's rest, not the recording's own
        rec = rec.with_rest({**rec.rest_override, **rest})
    if channels:
        chans = [c for c in channels if c in rec.channels]
        notes.extend(f"{path}: no {c} channel" for c in channels if c not in rec.channels)
    else:
        chans = [c for c in CHANNELS if c in rec.channels and c in in_preset]
    if not rec.phones:
        notes.append(f"{path}: no phone labels; the model stays at rest")
    labels = [s.label for s in rec.phones]
    missing = preset.missing(labels)
    if missing:
        notes.append(f"{path}: the preset has no entry or class for {', '.join(missing)} "
                     "(defaults used)")
    borrowed = preset.from_classes(labels)
    if borrowed:
        notes.append(f"{path}: values from classes: "
                     f"{'; '.join(r.describe() for r in borrowed)}")
    samples = {}
    for c in chans:
        s = channel_samples(preset, rec, c)
        if s is not None:
            samples[c] = s
    return Compared(str(path), samples), notes


def pooled(compared: Sequence[Compared]) -> dict[str, ErrorStats]:
    """Per channel, the figures over the frames of every recording that has the channel."""
    order = [c for c in CHANNELS if any(c in r.samples for r in compared)]
    return {c: pooled_figures([r.samples[c] for r in compared if c in r.samples])
            for c in order}


def profile_text(preset: Preset) -> str:
    return ", ".join(f"{c} {p.offset_mm:+.3f} mm x {p.gain:.4f}"
                     + ("" if p.rest_mm is None else f", rest {p.rest_mm:.3f} mm")
                     for c, p in preset.speaker.items())


def _f(v: float, fmt: str = ".3f") -> str:
    return "-" if v is None or math.isnan(v) else format(v, fmt)


def table_rows(name: str, figs: dict[str, ErrorStats], w: int) -> list[str]:
    rows = []
    for c, e in figs.items():
        a = e.adapted
        rows.append(
            f"{name:<{w}}  {c:<4}  {_f(e.rmse_mm):>7}  {_f(e.mae_mm):>6}  {_f(e.corr, '+.3f'):>6}"
            f"  {_f(e.baseline_rmse_mm):>8}  {_f(a.rmse_mm if a else math.nan):>7}"
            f"  {_f(a.offset_mm if a else math.nan, '+.3f'):>7}"
            f"  {_f(a.gain if a else math.nan, '.3f'):>6}  {e.n:>6}")
    return rows


def table_header(w: int) -> str:
    return (f"{'recording':<{w}}  ch       RMSE     MAE       r  baseline  adapted   offset"
            f"    gain       n   (mm)")


def run(args: argparse.Namespace) -> int:
    check_channels(args.channels)
    lowpass = lowpass_arg(args)
    notes: list[str] = []
    if args.session is not None:
        if args.recordings:
            raise UserError("give recording files or --session, not both")
        session, named, notes = session_recordings(args.session)
        if not named:
            raise UserError("no recording of the session can be evaluated", args.session)
        base = Preset.load(args.preset) if args.preset else session.preset
        preset = speaker_preset(base, args.speaker, args.preset or args.session)
        own = lowpass is None  # the session's filter, already applied by its loading
        with running.engine(args) as mapper, \
                running.bar(args, "evaluate", "rec", len(named)) as update:
            compared = compare_recordings(preset, named, args.channels, notes,
                                          None if own else lowpass, mapper,
                                          lambda n, total: update(n, total))
        if own:
            lowpass = session.lowpass
    else:
        if not args.recordings or not args.preset:
            raise UserError("give --preset and recording files, or --session")
        preset = speaker_preset(Preset.load(args.preset), args.speaker, args.preset)
        with running.engine(args) as mapper, \
                running.bar(args, "evaluate", "rec", len(args.recordings)) as update:
            compared = compare(preset, args.recordings, args.channels, notes, lowpass, mapper,
                               lambda n, total: update(n, total))
    per_rec = [(r.path, {c: s.figures() for c, s in r.samples.items()}) for r in compared]
    pool = pooled(compared)
    if args.json:
        out: dict[str, Any] = {
            "recordings": [{"path": p, "channels": {c: e.to_json() for c, e in figs.items()}}
                           for p, figs in per_rec],
            "pooled": {c: e.to_json() for c, e in pool.items()},
            "data": data_text(lowpass),
        }
        if preset.speaker:
            out["speaker"] = {c: p.to_json() for c, p in preset.speaker.items()}
            if args.speaker:
                out["speaker_name"] = args.speaker
        print(json.dumps(out, allow_nan=False))
        return 0
    for n in notes:
        print(f"note: {n}", file=sys.stderr)
    if preset.speaker:
        whose = f"speaker {args.speaker}'s" if args.speaker else "the preset's speaker"
        print(f"{whose} profile is applied ({profile_text(preset)}); offset and gain below "
              "are on top of it")
    print(f"data: {data_text(lowpass)}")
    pooled_name = f"pooled ({len(per_rec)})"
    w = max([len(p) for p, _ in per_rec] + [9, len(pooled_name)])
    print(table_header(w))
    for p, figs in per_rec:
        for row in table_rows(p, figs, w):
            print(row)
        if not figs:
            print(f"{p:<{w}}  (no channel in common with the preset)")
    if len(per_rec) > 1:
        for row in table_rows(pooled_name, pool, w):
            print(row)
    # per channel its MAE over every frame of every recording (the pooled row), then the
    # mean over the channels
    mae = [e.mae_mm for e in pool.values() if not math.isnan(e.mae_mm)]
    if mae:
        over = f", each pooled over {len(per_rec)} recordings" if len(per_rec) > 1 else ""
        print(f"mean MAE over {len(mae)} channel(s){over}: {sum(mae) / len(mae):.3f} mm")
    print("r: Pearson r of data and model; baseline: RMSE of the rest value (the model at "
          "rest); adapted: RMSE after the least-squares offset + gain x model")
    return 0
