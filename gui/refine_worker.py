"""Run the core refinement off the main thread; the window stays responsive.

The refinement (and its first JIT compile) runs in a plain Python thread. That thread never
touches Qt: it leaves its progress and its outcome in fields guarded by a lock, and a timer
on the main thread picks them up and emits the signals. Emitting Qt signals that carry
Python objects from another thread can deadlock against the main thread (Qt's connection
lock on one side, Python's GIL on the other), so nothing here does.
Cancel sets a :class:`threading.Event` that the refinement polls once per iteration.
"""

from __future__ import annotations

import threading
import time
import traceback
from collections.abc import Callable, Mapping
from typing import TYPE_CHECKING, Any

from PySide6 import QtCore

from core.session import Session

if TYPE_CHECKING:  # jax loads with core.refine: only when a refinement runs
    from core.refine import RefineResult

#: a progress callback: gets the solver's report, returns True to stop
Progress = Callable[[Mapping[str, Any]], bool]
#: what the worker runs off the main thread: a refinement or a model selection
Job = Callable[[Progress, threading.Event], "RefineResult"]

_POLL_MS = 50


class RefineWorker(QtCore.QObject):
    """One refinement run. Emits, on the main thread, ``progressed(info)`` while it runs,
    then ``done(result)`` or ``failed(message)``, then ``finished()``."""

    progressed = QtCore.Signal(object)
    done = QtCore.Signal(object)
    failed = QtCore.Signal(str)
    finished = QtCore.Signal()

    def __init__(self, job: Job, session: Session,
                 parent: QtCore.QObject | None = None) -> None:
        super().__init__(parent)
        self.job = job
        self.session = session
        self.cancel_event = threading.Event()
        self.started_at = 0.0
        self._lock = threading.Lock()
        self._progress_info: Mapping[str, Any] | None = None
        self._outcome: tuple[str, object] | None = None
        self._thread = threading.Thread(target=self._run, name="coartic-refine", daemon=True)
        self._timer = QtCore.QTimer(self)
        self._timer.setInterval(_POLL_MS)
        self._timer.timeout.connect(self._poll)

    # -- main thread ---------------------------------------------------------------------
    def start(self) -> None:
        self.started_at = time.monotonic()
        self._thread.start()
        self._timer.start()

    def cancel(self) -> None:
        self.cancel_event.set()

    def isRunning(self) -> bool:  # noqa: N802 (the QThread name, kept for callers)
        return self._thread.is_alive()

    def wait(self, timeout_ms: int = 0) -> bool:
        """Wait for the thread to end (without processing events); True if it has."""
        if self._thread.ident is not None:
            self._thread.join(timeout_ms / 1000 if timeout_ms else None)
        return not self._thread.is_alive()

    def _poll(self) -> None:
        with self._lock:
            info, self._progress_info = self._progress_info, None
            outcome = self._outcome
        if info is not None:
            self.progressed.emit(info)
        if outcome is None:
            return
        self._timer.stop()
        kind, value = outcome
        if kind == "done":
            self.done.emit(value)
        else:
            self.failed.emit(value)
        self.finished.emit()

    # -- refinement thread (no Qt here) --------------------------------------------------
    def _progress(self, info: Mapping[str, Any]) -> bool:
        with self._lock:
            self._progress_info = info
        return self.cancel_event.is_set()

    def _run(self) -> None:
        try:
            outcome: tuple[str, object] = ("done", self.job(self._progress, self.cancel_event))
        except Exception as exc:  # reported in a dialog; never kills the window
            detail = "".join(traceback.format_exception_only(type(exc), exc)).strip()
            outcome = ("failed", detail)
        with self._lock:
            self._outcome = outcome
