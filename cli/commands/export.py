"""Write the curated preset of a session (its current values) as a preset file.

The preset carries the session's label map and model variant; its provenance names the
session and the last accepted refinement. A value outside its bounds is written as it is,
with a warning naming it.
"""

from __future__ import annotations

import argparse
import sys

NAME = "export"
HELP = "write the curated preset of a session"


def add_arguments(parser: argparse.ArgumentParser) -> None:
    parser.add_argument("session", metavar="SESSION", help="the session file (.json)")
    parser.add_argument("--out", required=True, metavar="PRESET", help="the preset to write")


def run(args: argparse.Namespace) -> int:
    from core.bounds import outside_bounds
    from core.errors import shown
    from core.session import Session, export_preset

    session = Session.load(args.session)
    preset = export_preset(session)
    preset.save(args.out)
    for what in outside_bounds(session.preset, session.bound):
        print(f"warning: {shown(args.session)}: outside its bounds: {what}", file=sys.stderr)
    n = len(preset.phonemes)
    print(f"wrote {shown(args.out)}: {n} phonemes, channels "
          f"{' '.join(preset.to_json()['channels']) or '-'}")
    return 0
