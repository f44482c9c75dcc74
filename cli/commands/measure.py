"""Measure the gestures of every token of some phonemes in a session, for data and model.

For each phoneme of ``--phones`` (or a quoted sequence such as ``"AH B AY"``, measured at its
central phone), every token in the session's recordings, and each channel: the landmarks
per MVIEW's findgest (onset, peak velocity, maximum constriction, release, offset) at
``--share`` of peak velocity, the gesture's duration, displacement, peak velocity and time to
peak velocity, and the positions at the landmarks, once for the recorded data and once for
the model. A landmark that is not found is left empty, with the reason in the ``missing``
column. The columns are described in docs/formats.md (*Measurements CSV*); the window's tokens
view writes the same file (Export Measurements).
"""

from __future__ import annotations

import argparse
import sys

NAME = "measure"
HELP = "gesture landmarks and figures of every token of some phonemes, data and model (CSV)"


def add_arguments(parser: argparse.ArgumentParser) -> None:
    parser.add_argument("session", metavar="SESSION", help="the session file (.json)")
    parser.add_argument("--phones", nargs="+", required=True, metavar="PHONE",
                        help="phonemes to measure (B P M), or quoted sequences (\"AH B AY\")")
    parser.add_argument("--out", required=True, metavar="FILE.csv", help="the CSV to write")
    parser.add_argument("--channels", nargs="+", metavar="CH",
                        help="channels to measure (default: every channel of the recordings)")
    parser.add_argument("--share", type=float, default=0.2, metavar="S",
                        help="share of peak velocity for onset and offset (default 0.2)")


def run(args: argparse.Namespace) -> int:
    from core.conditioning import data_text
    from core.errors import UserError, shown
    from core.measure import measure, write_csv
    from core.session import Session

    if not 0 < args.share < 1:
        raise UserError(f"--share must be between 0 and 1, not {args.share:g}")
    session = Session.load(args.session)
    pairs, problems = session.load_all()
    for p in problems:
        print(f"warning: {p} (left out)", file=sys.stderr)
    if not pairs:
        raise UserError("no recording of the session could be read", args.session)
    rows = measure(session.preset, [(ref.id, rec) for ref, rec in pairs], args.phones,
                   args.channels, args.share)
    write_csv(args.out, rows)
    tokens = {(r["query"], r["recording"], r["token"]) for r in rows}
    complete = sum(not r["missing"] for r in rows)
    print(f"wrote {shown(args.out)}: {len(tokens)} tokens, {len(rows)} rows "
          f"({complete} with every landmark found); data: {data_text(session.lowpass)}")
    return 0
