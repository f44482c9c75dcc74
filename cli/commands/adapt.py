"""Adapt a preset to a speaker: fit a per-channel offset (mm) and gain on recordings of that
speaker, the preset's phoneme values frozen, and write a preset carrying them as its speaker
profile, which ``synth`` and ``evaluate`` then apply (``offset + gain * F``).

The offset and gain of each channel are the least-squares fit over the frames of all the
given recordings pooled (each against its own rest value), on top of any profile the preset
already has. A channel with fewer than ``--min-frames`` finite frames is skipped with a note.
A gain that is not positive, or outside [1/--max-gain, --max-gain], is refused: nothing is
written, and the line says which channel (leave it out with ``--channels``). Prints the
pooled per-channel figures before and after; ``--json`` prints one JSON object instead.
"""

from __future__ import annotations

import argparse
import json
import math
import sys
from pathlib import Path

from cli.commands.evaluate import check_channels, profile_text
from core.adapt import MAX_GAIN, MIN_FRAMES, Outcome, adapt
from core.errors import UserError
from core.params import CHANNELS
from core.preset import Preset

NAME = "adapt"
HELP = "fit a per-channel speaker offset and gain onto recordings; write the adapted preset"


def add_arguments(parser: argparse.ArgumentParser) -> None:
    parser.add_argument("--preset", required=True, metavar="PRESET", help="the preset (.json)")
    parser.add_argument("recordings", nargs="+", metavar="RECORDING",
                        help="recordings of the speaker")
    parser.add_argument("--out", required=True, metavar="PRESET",
                        help="the adapted preset to write (may be the same file)")
    parser.add_argument("--channels", nargs="+", metavar="CH",
                        help=f"channels to adapt (default: those the preset and a recording "
                             f"have; known: {' '.join(CHANNELS)})")
    parser.add_argument("--min-frames", type=int, default=MIN_FRAMES, metavar="N",
                        help=f"skip a channel with fewer finite frames (default {MIN_FRAMES})")
    parser.add_argument("--max-gain", type=float, default=MAX_GAIN, metavar="G",
                        help=f"refuse a gain outside [1/G, G] (default {MAX_GAIN:g})")
    parser.add_argument("--json", action="store_true", help="print one JSON object only")


def _f(v: float | None, fmt: str = ".3f") -> str:
    return "-" if v is None or math.isnan(v) else format(v, fmt)


def run(args: argparse.Namespace) -> int:
    from core.loaders import load_recording

    if args.min_frames < 2:
        raise UserError(f"--min-frames must be at least 2, not {args.min_frames}")
    if not (math.isfinite(args.max_gain) and args.max_gain > 1.0):
        raise UserError(f"--max-gain must be a number above 1, not {args.max_gain}")
    check_channels(args.channels)
    preset = Preset.load(args.preset)
    recordings = [load_recording(p, label_map=preset.label_map) for p in args.recordings]
    if args.channels:
        channels = list(args.channels)
    else:
        in_preset = {c for chs in preset.phonemes.values() for c in chs}
        channels = [c for c in CHANNELS if c in in_preset
                    and any(c in r.channels for r in recordings)]
    if not channels:
        raise UserError("no channel in common between the preset and the recordings",
                        args.preset)
    res = adapt(preset, recordings, channels, args.min_frames, args.max_gain)
    bad = [a for a in res.channels.values() if a.outcome is Outcome.BAD_GAIN]
    if bad:
        raise UserError("; ".join(f"{a.channel}: {a.reason}" for a in bad)
                        + "; nothing written (leave the channel out with --channels)")
    if not res.adapted:
        raise UserError("no channel could be adapted ("
                        + "; ".join(f"{a.channel}: {a.reason}" for a in res.channels.values())
                        + "); nothing written")
    out = res.preset
    out.provenance = {**out.provenance, "speaker": {
        "adapted_from": str(args.preset),
        "recordings": [Path(p).name for p in args.recordings],
        "channels": res.adapted,
    }}
    try:
        out.save(args.out)
    except UserError as exc:  # "cannot write (reason)" or another reason
        reason = exc.message.removeprefix("cannot write ").strip()
        if not reason.startswith("("):
            reason = f"({reason})"
        raise UserError(f"cannot write the preset {reason}", args.out) from None
    if args.json:
        print(json.dumps({"out": str(args.out),
                          "channels": {c: a.to_json() for c, a in res.channels.items()}},
                         allow_nan=False))
        return 0
    if preset.speaker:
        print(f"the preset already carries a speaker profile ({profile_text(preset)}); "
              "the new one includes it")
    print(f"pooled over {len(recordings)} recording(s)        RMSE (mm)            r")
    print("ch     offset    gain       n   before   after   before   after  baseline")
    for c, a in res.channels.items():
        if a.outcome is not Outcome.ADAPTED:
            print(f"note: {c} skipped: {a.reason}", file=sys.stderr)
            continue
        p = a.profile_after
        print(f"{c:<4}  {p.offset_mm:+7.3f}  {p.gain:6.3f}  {a.before.n:>6}  "
              f"{_f(a.before.rmse_mm):>7}  {_f(a.after.rmse_mm):>6}  "
              f"{_f(a.before.corr, '+.3f'):>7}  {_f(a.after.corr, '+.3f'):>6}  "
              f"{_f(a.before.baseline_rmse_mm):>8}")
    print(f"wrote {args.out} (speaker profile on {' '.join(res.adapted)})")
    return 0
