"""Make sessions. ``session new OUT.json`` gathers recordings from files, folders (every
recording under them, each with its labels sidecar), EMU databases (their sessions' bundles;
the EMU session names the speaker) and list files, and writes a session of them.

A list file (``--list``) names one source a line: ``PATH [fit|validate] [SPEAKER]``, fields
separated by tabs (then a path may hold spaces) or white space, ``#`` starting a comment,
relative paths taken from the list file's folder. ``--speaker-pattern REGEX`` takes a
recording's speaker from its file name (the first group, else the whole match; for HPRC
``^([FM]\\d+)_``); a speaker in the list file comes first, the EMU session last.

Each problem (a missing path, an empty folder, a broken bundle, a file given twice, a pattern
that matches nothing) is one line on stderr and the rest is kept; then a summary of the
recordings per role and speaker. The session is written atomically, never over an existing
file without ``--force``. The exit status is 2 only when no recording was usable (nothing is
written then).
"""

from __future__ import annotations

import argparse
import sys
from pathlib import Path

NAME = "session"
HELP = "make a session from recordings, folders, EMU databases and list files"


def add_arguments(parser: argparse.ArgumentParser) -> None:
    sub = parser.add_subparsers(dest="action", metavar="ACTION", required=True)
    new = sub.add_parser("new", help="write a new session of the recordings given",
                         description=__doc__,
                         formatter_class=argparse.RawDescriptionHelpFormatter)
    new.add_argument("out", metavar="OUT.json", help="the session file to write")
    new.add_argument("--preset", metavar="PRESET",
                     help="the preset the session starts from (default: the bundled "
                     "sessions/demo_preset.json)")
    new.add_argument("--fit", nargs="+", action="extend", default=[], metavar="PATH",
                     help="recordings, folders or EMU databases to fit")
    new.add_argument("--validate", nargs="+", action="extend", default=[], metavar="PATH",
                     help="recordings, folders or EMU databases that only judge the fit")
    new.add_argument("--list", action="append", default=[], metavar="FILE",
                     help="a text file of paths, one a line, with optional role and speaker")
    new.add_argument("--speaker-pattern", metavar="REGEX",
                     help="take the speaker from the file name (first group, else the match)")
    new.add_argument("--force", action="store_true", help="replace OUT if it exists")


def run(args: argparse.Namespace) -> int:
    from core import corpus
    from core.errors import UserError, shown
    from core.files import DEFAULT_PRESET, bundled
    from core.preset import Preset
    from core.recording_refs import FIT, VALIDATE

    out = Path(args.out)
    if out.exists() and not args.force:
        raise UserError("exists already; give --force to replace it", out)
    if not (args.fit or args.validate or args.list):
        raise UserError("no recordings given: name them with --fit, --validate or --list")
    pattern = (None if args.speaker_pattern is None
               else corpus.compile_pattern(args.speaker_pattern))
    preset = Preset.load(args.preset or bundled(DEFAULT_PRESET))
    found = corpus.Gathered()
    for role, paths in ((FIT, args.fit), (VALIDATE, args.validate)):
        for p in paths:
            found.extend(corpus.expand(p, role))
    for listed in args.list:
        found.extend(corpus.read_list(listed))
    session, problems = corpus.build_session(found.sources, preset, out, pattern)
    for line in found.problems + problems:
        print(f"coartic session new: {line}", file=sys.stderr)
    if not session.recordings:
        print(f"coartic session new: no usable recording found; {shown(out)} not written",
              file=sys.stderr)
        return 2
    session.save(out)
    lines = corpus.summary(session)
    skipped = f"; {found.skipped} file(s) that are no recording skipped" if found.skipped else ""
    print(f"wrote {shown(out)}: {lines[0]}{skipped}", file=sys.stderr)
    for line in lines[1:]:
        print(line, file=sys.stderr)
    return 0
