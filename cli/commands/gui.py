"""Open the desktop workbench: tune the model against recordings, refine it, export presets.

With no argument it opens the bundled demo session. A SESSION file (.json) opens that session;
RECORDING files start a new, unsaved session over them. ``--screenshot PATH`` renders the main
window to a PNG and exits (works without a display).
"""

from __future__ import annotations

import argparse

NAME = "gui"
HELP = "the desktop app (with no argument: the bundled demo session)"


def add_arguments(parser: argparse.ArgumentParser) -> None:
    parser.add_argument("paths", nargs="*", metavar="SESSION | RECORDING",
                        help="a session file, or recording files to open in a new session")
    parser.add_argument("--screenshot", metavar="PATH",
                        help="render the main window to this PNG file and exit")


def run(args: argparse.Namespace) -> int:
    from gui.app import main  # Qt is loaded only when the GUI is asked for

    return int(main(args))
