"""What the long commands (``fit``, ``fit --select``, ``evaluate``) share: where their
independent tasks run (``--workers``, ``--scheduler``, :mod:`core.parallel`) and their
progress on the terminal (``--progress``, a tqdm bar on stderr: rate and ETA).

The bar shows only when stderr is a terminal, or always with ``--progress``; it never
writes to stdout, so that ``--json`` output stays one clean object."""

from __future__ import annotations

import argparse
import contextlib
import sys
from collections.abc import Callable, Iterator, Mapping
from typing import Any

#: what a command's progress callback gets (a refinement's or a selection's report)
Report = Callable[[Mapping[str, Any]], Any]


def add_arguments(parser: argparse.ArgumentParser, what: str) -> None:
    """``--workers N``, ``--scheduler ADDRESS`` and ``--progress``; ``what``: the tasks."""
    parser.add_argument("--workers", type=int, metavar="N",
                        help=f"run {what} on a local Dask cluster of N worker processes "
                             "(default: in this process)")
    parser.add_argument("--scheduler", metavar="ADDRESS",
                        help=f"run {what} on the existing Dask scheduler at ADDRESS "
                             "(tcp://host:8786)")
    parser.add_argument("--progress", action="store_true",
                        help="show progress on stderr even when it is not a terminal")


def engine(args: argparse.Namespace) -> contextlib.AbstractContextManager:
    """The :func:`core.parallel.mapper` the arguments ask for."""
    from core.parallel import mapper

    return mapper(getattr(args, "workers", None), getattr(args, "scheduler", None))


def shown(args: argparse.Namespace) -> bool:
    """Whether progress is shown: ``--progress``, or stderr is a terminal."""
    return bool(getattr(args, "progress", False)) or sys.stderr.isatty()


@contextlib.contextmanager
def bar(args: argparse.Namespace, desc: str, unit: str, total: int | None = None
        ) -> Iterator[Callable[[int, int | None, str | None], None]]:
    """A tqdm bar on stderr (or nothing, see :func:`shown`); yields ``update(n, total,
    note)``: ``n`` done of ``total`` (a smaller ``n`` than before starts the bar again: a
    new solve), ``note`` after the figures."""
    if not shown(args):
        yield lambda n, total=None, note=None: None
        return
    from tqdm import tqdm

    with tqdm(total=total, desc=desc, unit=unit, file=sys.stderr, dynamic_ncols=True,
              leave=True) as t:
        def update(n: int, total: int | None = None, note: str | None = None) -> None:
            if n < t.n or (total is not None and total != t.total):
                t.reset(total=total if total is not None else t.total)
            if n > t.n:
                t.update(n - t.n)
            if note is not None:
                t.set_postfix_str(note, refresh=False)

        yield update


@contextlib.contextmanager
def fit_progress(args: argparse.Namespace, selecting: bool, max_iter: int
                 ) -> Iterator[Report]:
    """The progress callback of ``coartic fit``: a selection counts its candidates' fits
    (done of all folds' and the refit's), a refinement its iterations (of ``max_iter``, per
    solve)."""
    if selecting:
        with bar(args, "selection", "fit") as update:
            def report(info: Mapping[str, Any]) -> None:
                if "done" in info:
                    note = str(info.get("stage", ""))
                    if "label" in info:
                        note += f", {info['label']}"
                    update(int(info["done"]), int(info["total"]), note)
            yield report
        return
    with bar(args, "fit", "it", max_iter) as update:
        def report(info: Mapping[str, Any]) -> None:
            if "iteration" in info:
                cost = info.get("best_cost")
                update(int(info["iteration"]), max_iter,
                       None if cost is None else f"cost {float(cost):.4g}")
        yield report
