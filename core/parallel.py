"""Independent tasks mapped in this process or on Dask (``dask.distributed``).

A selection's folds and a corpus-wide ``evaluate``'s recordings are independent tasks. A
:class:`Mapper` runs ``fn`` on each item and returns the results in the items' order:

* :class:`InProcess` (the default): one after the other in this process, so that the
  compiled functions are shared, ``cancel`` is seen at once and ``fn`` may report progress;
* :class:`OnDask`: each item a task of a ``dask.distributed`` client (a local cluster of
  worker processes, :func:`mapper` ``workers=N``, or an existing scheduler,
  ``scheduler=ADDRESS``). A task that raises is retried ``retries`` times; one whose worker
  process dies is given to another worker by the scheduler. Results come back in the
  items' order whatever the order they finish in, so what is made of them is the same as
  in process.

``fn`` and the items must pickle (a module-level function, a :func:`functools.partial` of
one) and be importable on the workers. The model's modules switch jax to 64-bit floats
when they are imported, so a worker that unpickles a task of theirs computes as this
process does.
"""

from __future__ import annotations

import contextlib
import logging
import threading
from collections.abc import Callable, Iterator, Sequence
from typing import Any, Protocol, TypeVar

from .errors import UserError

T = TypeVar("T")
R = TypeVar("R")

#: how often a task that raised is run again (a worker that dies is handled by the scheduler)
RETRIES = 2

#: how long a client tries to reach an existing scheduler
CONNECT_TIMEOUT = "10s"

#: ``done(n_done, n_total)`` after each task
DoneFn = Callable[[int, int], Any]


class Mapper(Protocol):
    """Runs ``fn`` on every item; see the module text."""

    local: bool

    def map(self, fn: Callable[[T], R], items: Sequence[T], done: DoneFn | None = None,
            cancel: threading.Event | None = None) -> list[R | None]:
        """``[fn(item) for item in items]``; with ``cancel`` set, the items not yet run are
        None. ``done`` is called in this process after each task."""
        ...


class InProcess:
    """Each task in turn, in this process."""

    local = True

    def map(self, fn: Callable[[T], R], items: Sequence[T], done: DoneFn | None = None,
            cancel: threading.Event | None = None) -> list[R | None]:
        out: list[R | None] = []
        for item in items:
            if cancel is not None and cancel.is_set():
                out.append(None)
                continue
            out.append(fn(item))
            if done is not None:
                done(len(out), len(items))
        return out


class OnDask:
    """Each task on a ``dask.distributed`` client, retried ``retries`` times if it raises."""

    local = False

    def __init__(self, client: Any, retries: int = RETRIES) -> None:
        self.client, self.retries = client, retries

    def map(self, fn: Callable[[T], R], items: Sequence[T], done: DoneFn | None = None,
            cancel: threading.Event | None = None) -> list[R | None]:
        from distributed import as_completed

        futures = [self.client.submit(fn, item, retries=self.retries, pure=False)
                   for item in items]
        index = {f.key: i for i, f in enumerate(futures)}
        out: list[R | None] = [None] * len(futures)
        n = 0
        try:
            for fut in as_completed(futures):
                out[index[fut.key]] = fut.result()
                n += 1
                if done is not None:
                    done(n, len(futures))
                if cancel is not None and cancel.is_set():
                    break
        finally:
            self.client.cancel([f for f in futures if not f.done()])
        return out


@contextlib.contextmanager
def mapper(workers: int | None = None, scheduler: str | None = None,
           retries: int = RETRIES) -> Iterator[Mapper]:
    """The mapper the command line asks for: in process (neither given), a local cluster of
    ``workers`` processes (one thread each) for the time of the ``with``, or the existing
    scheduler at ``scheduler`` (``tcp://host:8786``). UserError when the cluster cannot be
    started or the scheduler not reached."""
    if workers is not None and workers < 1:
        raise UserError(f"--workers must be at least 1 (got {workers})")
    if workers and scheduler:
        raise UserError("give --workers or --scheduler, not both")
    if not workers and not scheduler:
        yield InProcess()
        return
    from distributed import Client, LocalCluster

    logging.getLogger("distributed").setLevel(logging.ERROR)
    with contextlib.ExitStack() as stack:
        try:
            if workers:
                cluster = stack.enter_context(LocalCluster(
                    n_workers=workers, threads_per_worker=1, processes=True,
                    dashboard_address=":0", silence_logs=logging.ERROR))
                client = stack.enter_context(Client(cluster))
            else:
                client = stack.enter_context(Client(scheduler, timeout=CONNECT_TIMEOUT))
        except (OSError, TimeoutError) as exc:
            where = f"the scheduler {scheduler}" if scheduler else f"{workers} local workers"
            raise UserError(f"cannot start the work on {where}: {exc}") from None
        yield OnDask(client, retries)


__all__ = ["RETRIES", "DoneFn", "InProcess", "Mapper", "OnDask", "mapper"]
