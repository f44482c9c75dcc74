"""Animate a phone sequence under a preset, in a format a talking head reads.

The phones come from --labels (an MBROLA .pho file, a Praat TextGrid whose phone tier is
chosen by name or given with --tier, or a .lab file in seconds or HTK 100 ns units) or from
--phones, a typed string of NAME:MS items ("_:200 b:80 a:120 _:200"), or from a session's
recording (--session S --recording ID), with its labels as edited in the session (and the
session's preset unless --preset is given).

--format csv (default): time_s and one column per channel, the model's displacements from
rest in mm (absolute positions with --rest, or with --speaker from the speaker's rest).
--speaker NAME applies that speaker's profile of the preset (its offset and gain). --format
fap: an MPEG-4 FAP file in FAP units (--mns0, --mw0: the head's mouth-nose separation and
mouth width in mm). --format livelink: a Live Link Face CSV of ARKit blendshape weights 0-1.
Which channel drives which FAP or blendshape is a mapping file (--mapping overrides the one
shipped). See docs/formats.md.

--rate-scale F speaks the phones F times as fast (durations divided by F) and applies the
preset's speech-rate behaviour (T_rate from model.rate_ref)."""

from __future__ import annotations

import argparse
import math
import sys
from pathlib import Path
from typing import Any

from cli.commands.evaluate import speaker_preset
from core import animation
from core.errors import UserError, shown
from core.files import write_atomic
from core.labels import REST
from core.preset import Preset
from core.recording import Segment
from core.timings import phones_from_string, read_phones, scale_rate

NAME = "synth"
HELP = "animate a phone sequence under a preset: CSV, MPEG-4 FAP or Live Link Face CSV"


def add_arguments(parser: argparse.ArgumentParser) -> None:
    parser.add_argument("--preset", help="preset JSON file (default with --session: the "
                        "session's preset)")
    src = parser.add_mutually_exclusive_group(required=True)
    src.add_argument("--labels", help=".pho, TextGrid or .lab file of the phones")
    src.add_argument("--phones", metavar="'NAME:MS ...'",
                     help="typed phones with durations in ms: '_:200 b:80 a:120 _:200'")
    src.add_argument("--session", metavar="SESSION",
                     help="the phones of a session's recording (--recording), as the session "
                          "holds them (with its edited labels)")
    parser.add_argument("--recording", metavar="ID",
                        help="with --session: the recording's id in the session")
    parser.add_argument("--out", required=True, help="file to write ('-' for stdout)")
    parser.add_argument("--format", choices=animation.FORMATS, default="csv",
                        help="csv (mm), fap (MPEG-4 FAP file) or livelink (ARKit blendshapes)")
    parser.add_argument("--fps", "--rate", dest="fps", type=float, default=100.0, metavar="N",
                        help="frames per second of the output (default 100)")
    parser.add_argument("--rate-scale", type=float, default=1.0, metavar="F",
                        help="speak F times as fast (durations / F), with the preset's "
                        "speech-rate behaviour (default 1)")
    parser.add_argument("--channels", nargs="+", metavar="CH",
                        help="channels to animate (default: every channel of the preset)")
    parser.add_argument("--speaker", metavar="NAME",
                        help="apply this speaker's profile of the preset (offset and gain; "
                             "csv: positions from the speaker's rest)")
    parser.add_argument("--tier", help="TextGrid tier holding the phones")
    parser.add_argument("--rest", nargs="+", metavar="CH=MM", default=[],
                        help="csv: add a rest value to a channel (LO=25.2): absolute positions")
    parser.add_argument("--mns0", type=float, default=animation.DEFAULT_MNS0_MM, metavar="MM",
                        help="fap: the head's mouth-nose separation "
                        f"(default {animation.DEFAULT_MNS0_MM:g} mm)")
    parser.add_argument("--mw0", type=float, default=animation.DEFAULT_MW0_MM, metavar="MM",
                        help="fap: the head's mouth width "
                        f"(default {animation.DEFAULT_MW0_MM:g} mm)")
    parser.add_argument("--mapping", metavar="JSON",
                        help="fap/livelink: a mapping file replacing the shipped one")


def _rest_values(items: list[str]) -> dict[str, float]:
    out = {}
    for it in items:
        name, _, val = it.partition("=")
        try:
            out[name.strip()] = float(val)
        except ValueError:
            raise UserError(f"--rest wants CH=MM (LO=25.2), not {it!r}") from None
    return out


def _phones(args: argparse.Namespace, session: Any) -> tuple[str, list[Segment], list[str]]:
    if args.phones is not None:
        return "--phones", *phones_from_string(args.phones)
    if session is not None:
        return _session_phones(session, args.recording, args.session)
    return args.labels, *read_phones(Path(args.labels), tier=args.tier)


def _session_phones(session: Any, rid: str | None, where: str
                    ) -> tuple[str, list[Segment], list[str]]:
    """The phones of the session's recording ``rid``, as the session holds them."""
    ids = [r.id for r in session.recordings]
    if rid is None:
        raise UserError(f"--session needs --recording ID (its recordings: {', '.join(ids)})")
    ref = next((r for r in session.recordings if r.id == rid), None)
    if ref is None:
        raise UserError(f"no recording {rid!r} in the session (its recordings: "
                        f"{', '.join(ids)})", where)
    rec = session.load_recording(ref)
    if not rec.phones:
        raise UserError(f"recording {rid!r} has no phone labels to animate", where)
    return f"{where} ({rid})", list(rec.phones), []


def run(args: argparse.Namespace) -> int:
    if not (math.isfinite(args.fps) and args.fps > 0):
        raise UserError("--fps (--rate) must be a positive number of frames per second, "
                        f"not {args.fps}")
    if not (math.isfinite(args.rate_scale) and args.rate_scale > 0):
        raise UserError(f"--rate-scale must be a positive number, not {args.rate_scale}")
    session = None
    if args.session is not None:
        from core.session import Session

        session = Session.load(args.session)
    elif args.recording is not None:
        raise UserError("--recording picks a recording of --session, which is not given")
    if args.preset is None and session is None:
        raise UserError("give --preset (or --session, whose preset is then used)")
    base = Preset.load(args.preset) if args.preset else session.preset
    preset = speaker_preset(base, args.speaker, args.preset or args.session)
    rest = {**({c: p.rest_mm for c, p in preset.speaker.items() if p.rest_mm is not None}
               if args.speaker else {}), **_rest_values(args.rest)}
    where, phones, warnings = _phones(args, session)
    if args.rate_scale != 1.0:
        phones = scale_rate(phones, args.rate_scale)
    name = "coartic" if args.out == "-" else Path(args.out).stem
    anim = animation.animate(preset, phones, args.fps, args.channels, name=name, rest=rest)
    settings = animation.ExportSettings(args.mns0, args.mw0, args.mapping)
    text, out_warnings = animation.render(anim, args.format, settings)
    if args.out == "-":
        sys.stdout.write(text)
    else:
        write_atomic(args.out, text.encode("utf-8"))
    for w in warnings:
        print(f"warning: {where}: {w}", file=sys.stderr)
    if rest and args.format != "csv":
        print(f"warning: --rest applies to the csv format only; the {args.format} file holds "
              "displacements from rest", file=sys.stderr)
    labels = [s.label for s in phones]
    missing = [m for m in preset.missing(labels) if m != REST]
    if missing:
        print(f"warning: {args.preset or args.session}: no entry or class for "
              f"{', '.join(missing)}; "
              "their segments use the default parameters", file=sys.stderr)
    borrowed = preset.from_classes(labels)
    if borrowed:
        print(f"note: {args.preset or args.session}: values from classes: "
              f"{'; '.join(r.describe() for r in borrowed)}", file=sys.stderr)
    for w in out_warnings:
        print(f"warning: {args.format}: {w}", file=sys.stderr)
    if args.out != "-":
        print(f"{shown(args.out)}: {anim.times.size} frames at {args.fps:g} fps, {len(phones)} "
              f"phones, {args.format}, channels {' '.join(anim.channels)}")
    return 0
