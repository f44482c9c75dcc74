"""The ``coartic`` command line: one program, one module per subcommand in ``cli.commands``.

Each command module defines ``NAME``, ``HELP``, ``add_arguments(parser)`` and ``run(args) -> int``.
Errors the user can fix (a bad file, a missing channel) are raised as :class:`UserError` and
printed as one line naming the file and the problem; the exit status is then 2.
"""

from __future__ import annotations

import argparse
import sys
from collections.abc import Sequence

from cli.commands import (
    adapt,
    evaluate,
    export,
    figures,
    fit,
    gui,
    inspect,
    measure,
    session,
    synth,
)
from core.errors import UserError

#: subcommand modules, in the order ``--help`` lists them
MODULES = (gui, inspect, session, fit, evaluate, adapt, synth, export, measure, figures)
COMMANDS = tuple(m.NAME for m in MODULES)


def build_parser() -> argparse.ArgumentParser:
    parser = argparse.ArgumentParser(
        prog="coartic",
        description="Tune the Cosi et al. (2002) lip coarticulation model against real "
        "articulatory recordings, refine it, and export presets.",
    )
    sub = parser.add_subparsers(dest="command", metavar="COMMAND", required=True)
    for mod in MODULES:
        p = sub.add_parser(mod.NAME, help=mod.HELP, description=mod.__doc__)
        mod.add_arguments(p)
        p.set_defaults(_run=mod.run)
    return parser


def _printable_streams() -> None:
    """File names need not be UTF-8: print them escaped rather than fail on them under a
    strict UTF-8 (or ASCII) locale."""
    for stream in (sys.stdout, sys.stderr):
        reconfigure = getattr(stream, "reconfigure", None)
        if reconfigure is not None:
            try:
                reconfigure(errors="backslashreplace")
            except (ValueError, OSError):  # a stream that cannot change (a test's capture)
                pass


def main(argv: Sequence[str] | None = None) -> int:
    _printable_streams()
    parser = build_parser()
    args = parser.parse_args(argv)
    try:
        return int(args._run(args) or 0)
    except UserError as exc:
        print(f"coartic {args.command}: {exc}", file=sys.stderr)
        return 2
    except KeyboardInterrupt:
        print(f"coartic {args.command}: interrupted", file=sys.stderr)
        return 130


if __name__ == "__main__":  # pragma: no cover
    sys.exit(main())
