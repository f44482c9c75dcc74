"""Describe recordings: format, sampling rate, duration, channels with their ranges and rest
values, sensors, phone and word labels, and anything the loader noticed.

A file that cannot be read gets one line on stderr naming it and the problem; the others are
still described, and the exit status is then 2. ``--json`` prints one JSON object:
``{"recordings": [...], "errors": [{"path": ..., "error": ...}]}``.
"""

from __future__ import annotations

import argparse
import json
import sys
from pathlib import Path
from typing import Any

from core.errors import UserError
from core.jsonio import read_json_file

NAME = "inspect"
HELP = "describe recordings: format, rate, duration, channels, labels"


def add_arguments(parser: argparse.ArgumentParser) -> None:
    parser.add_argument("recordings", nargs="+", metavar="RECORDING",
                        help="recording files (MVIEW .mat, EMU _bndl.json, MOCHA .ema, EST "
                        "track, AG50x .pos, C3D, CSV/TSV)")
    parser.add_argument("--format", metavar="FORMAT",
                        help="read as this format instead of detecting it (mview, emu, "
                        "mocha-ascii, est, ag50x, c3d, csv)")
    parser.add_argument("--mapping", metavar="NAME|FILE",
                        help="channel mapping: a built-in name (hprc, emu, mocha, ag501, "
                        "generic, csv) or a mapping .json file")
    parser.add_argument("--labels", metavar="FILE",
                        help="labels to use (TextGrid, .lab, .labels.json) instead of the "
                        "recording's own")
    parser.add_argument("--rate", type=float, metavar="HZ",
                        help="sampling rate of a CSV table without a time column")
    parser.add_argument("--segments", action="store_true",
                        help="list every phone and word with its times")
    parser.add_argument("--json", action="store_true", help="print one JSON object only")


def _mapping_arg(value: str | None) -> Any:
    if value is None:
        return None
    p = Path(value)
    if p.suffix.lower() == ".json" or p.is_file():
        return read_json_file(p, "mapping")
    return value


def _labels_line(segs: list, limit: int = 40) -> str:
    labels = [s.label if s.label else "''" for s in segs]
    shown = " ".join(labels[:limit])
    return shown + (f" ... (+{len(labels) - limit})" if len(labels) > limit else "")


def describe(rec: Any, segments: bool = False) -> str:
    from core.loaders import describe_format
    from core.recording import rate_text

    s = rec.summary()
    out = [str(rec.path)]
    out.append(f"  format    {rec.format} ({describe_format(rec.format)})")
    out.append(f"  rate      {rec.rate:g} Hz, {rec.n_frames} frames, {rec.duration:.3f} s"
               + (f" (from {rec.t0:.3f} s)" if rec.t0 else ""))
    if rec.audio is not None and rec.audio_rate:
        out.append(f"  audio     {rec.audio_rate:g} Hz, {len(rec.audio) / rec.audio_rate:.3f} s")
    else:
        out.append("  audio     none")
    out.append(f"  mapping   {rec.mapping.name}")
    if rec.channels:
        out.append(f"  channels  {'name':<6} {'min':>8}  {'max':>8}  {'rest':>8}  {'unit':<4}  "
                   f"{'missing':>7}  from")
        for c, info in s["channels"].items():
            lo = "-" if info["min"] is None else f"{info['min']:.2f}"
            hi = "-" if info["max"] is None else f"{info['max']:.2f}"
            rest = f"{info['rest']:.2f}" + ("*" if info["rest_overridden"] else "")
            out.append(f"            {c:<6} {lo:>8}  {hi:>8}  {rest:>8}  {info['unit']:<4}  "
                       f"{info['missing']:>7}  {info['from']}")
    else:
        out.append("  channels  none")
    sensors = []
    aliases = {v: k for k, v in rec.mapping.aliases.items()}
    for name, axes in s["sensors"].items():
        alias = f"={aliases[name]}" if name in aliases else ""
        sensors.append(f"{name}{alias}({''.join(axes)})")
    out.append(f"  sensors   {' '.join(sensors)}")
    if rec.meta.get("unused_sensors"):
        out.append(f"  unused    {rec.meta['unused_sensors']} (zero throughout)")
    if rec.labels_path is not None and rec.labels_path != rec.path:
        out.append(f"  labels    {rec.labels_path}")
    out.append(f"  phones    {len(rec.phones)}" + (f": {_labels_line(rec.phones)}"
                                                   if rec.phones else ""))
    if rec.words:
        out.append(f"  words     {len(rec.words)}: {_labels_line(rec.words)}")
    speech = rate_text(rec)
    if speech is not None:
        out.append(f"  speech    {speech}")
    if segments:
        for kind, segs in (("phone", rec.phones), ("word", rec.words)):
            for seg in segs:
                out.append(f"    {kind:<5} {seg.start:8.3f} {seg.end:8.3f}  {seg.label}")
    for key in ("sentence", "dbconfig"):
        if rec.meta.get(key):
            out.append(f"  {key:<9} {rec.meta[key]}")
    for w in rec.warnings:
        out.append(f"  warning   {w}")
    return "\n".join(out)


def run(args: argparse.Namespace) -> int:
    from core.loaders import load_recording

    mapping = _mapping_arg(args.mapping)
    results: list[dict] = []
    errors: list[dict] = []
    texts: list[str] = []
    for path in args.recordings:
        try:
            rec = load_recording(path, format=args.format, mapping=mapping, labels=args.labels,
                                 rate=args.rate)
        except UserError as exc:
            msg = str(exc) if exc.path else f"{path}: {exc}"
            errors.append({"path": path, "error": msg})
            if not args.json:
                print(f"coartic inspect: {msg}", file=sys.stderr)
            continue
        if args.json:
            results.append(rec.summary())
        else:
            texts.append(describe(rec, args.segments))
    if args.json:
        print(json.dumps({"recordings": results, "errors": errors}, indent=1))
    elif texts:
        print("\n\n".join(texts))
    return 2 if errors else 0
