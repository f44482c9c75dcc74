"""Draw the behaviours of the paper's figures 1-4 (dominance, exponents and rate,
temporal resistance, shape function) from the model, as PNG files."""

from __future__ import annotations

import argparse

from core.errors import UserError

NAME = "figures"
HELP = "draw the behaviours of figures 1-4 of Cosi et al. (2002) as PNGs"


def add_arguments(parser: argparse.ArgumentParser) -> None:
    parser.add_argument("--out", required=True, metavar="DIR", help="folder to write PNGs to")


def run(args: argparse.Namespace) -> int:
    from core.figures import write_all

    try:
        paths = write_all(args.out)
    except OSError as exc:
        raise UserError(f"cannot write figures ({exc.strerror or exc})", args.out) from None
    for p in paths:
        print(p)
    return 0
