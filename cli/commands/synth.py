"""Write the trajectories of a labelled phone sequence under a preset, as a talking head
needs them: a CSV with ``time_s`` and one column per channel, each naming its unit.

The labels are a Praat TextGrid (the phone tier is chosen by name, or given with --tier) or
a ``.lab`` file (``start end label`` lines in seconds, or HTK 100 ns units). The values are
the model's displacements from rest (mm), or absolute positions with --rest."""

from __future__ import annotations

import argparse
import csv
import math
import sys
from pathlib import Path

import numpy as np

from core.errors import UserError, shown
from core.files import atomic_write
from core.labels import REST
from core.loaders import read_labels
from core.loaders._common import check_segments
from core.params import CHANNELS
from core.preset import Preset
from core.recording import speech_rate
from core.synthesis import trajectories

NAME = "synth"
HELP = "trajectories of a labelled phone sequence under a preset, as CSV"


def add_arguments(parser: argparse.ArgumentParser) -> None:
    parser.add_argument("--preset", required=True, help="preset JSON file")
    parser.add_argument("--labels", required=True, help="TextGrid or .lab file of the phones")
    parser.add_argument("--out", required=True, help="CSV file to write ('-' for stdout)")
    parser.add_argument("--rate", type=float, default=100.0, metavar="HZ",
                        help="frame rate of the output (default 100 Hz)")
    parser.add_argument("--channels", nargs="+", metavar="CH",
                        help="channels to write (default: every channel of the preset)")
    parser.add_argument("--tier", help="TextGrid tier holding the phones")
    parser.add_argument("--rest", nargs="+", metavar="CH=MM", default=[],
                        help="add a rest value to a channel (LO=25.2): absolute positions")


def _rest_values(items: list[str]) -> dict[str, float]:
    out = {}
    for it in items:
        name, _, val = it.partition("=")
        try:
            out[name.strip()] = float(val)
        except ValueError:
            raise UserError(f"--rest wants CH=MM (LO=25.2), not {it!r}") from None
    return out


def run(args: argparse.Namespace) -> int:
    if not (math.isfinite(args.rate) and args.rate > 0):
        raise UserError(f"--rate must be a positive number of frames per second, not {args.rate}")
    preset = Preset.load(args.preset)
    labels = Path(args.labels)
    phones = read_labels(labels, tier=args.tier).phones
    if not phones:
        raise UserError("no phone segments to synthesise", labels)
    start = min(s.start for s in phones)
    end = max(s.end for s in phones)
    phones, warnings = check_segments(labels, phones, start, end, "phone")
    channels = args.channels or preset.channel_names()
    if not channels:
        raise UserError("the preset has no channels; give --channels", args.preset)
    unknown = [c for c in channels if c not in CHANNELS]
    if unknown:
        raise UserError(f"unknown channel(s) {', '.join(unknown)} (known: {', '.join(CHANNELS)})")
    rest = _rest_values(args.rest)
    missing = [m for m in preset.missing(s.label for s in phones) if m != REST]
    times = np.arange(start, end + 0.5 / args.rate, 1.0 / args.rate)
    rate = speech_rate(phones, preset.label_map)
    f = trajectories(preset, phones, times, channels, speech_rate=rate)
    header = ["time_s"] + [f"{c}_{preset.channels.get(c, {}).get('unit', 'mm')}" for c in channels]
    rows = np.column_stack([times] + [f[c] + rest.get(c, 0.0) for c in channels])
    if args.out == "-":
        _write(sys.stdout, header, rows)
    else:
        with atomic_write(args.out, "w", newline="") as fh:  # never a half-written CSV
            _write(fh, header, rows)
    for w in warnings:
        print(f"warning: {shown(labels)}: {w}", file=sys.stderr)
    if missing:
        print(f"warning: {shown(args.preset)}: no entry for {', '.join(missing)}; "
              "their segments use the default parameters", file=sys.stderr)
    if args.out != "-":
        print(f"{shown(args.out)}: {len(times)} frames at {args.rate:g} Hz, {len(phones)} phones, "
              f"channels {' '.join(channels)}")
    return 0


def _write(fh, header: list[str], rows: np.ndarray) -> None:
    w = csv.writer(fh)
    w.writerow(header)
    for r in rows:
        w.writerow([_fmt(v) for v in r])


def _fmt(v: float) -> str:
    s = f"{v:.6f}"
    return "0.000000" if s == "-0.000000" else s
