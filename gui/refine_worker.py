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
from typing import Any

from PySide6 import QtCore

from . import backend

_POLL_MS = 50


class RefineWorker(QtCore.QObject):
    """One refinement run. Emits, on the main thread, ``progressed(info)`` while it runs,
    then ``done(result)`` or ``failed(message)``, then ``finished()``."""

    progressed = QtCore.Signal(object)
    done = QtCore.Signal(object)
    failed = QtCore.Signal(str)
    finished = QtCore.Signal()

    def __init__(self, recordings: list[Any], preset: Any, session: Any, options: Any,
                 parent: QtCore.QObject | None = None) -> None:
        super().__init__(parent)
        self.recordings = list(recordings)
        self.preset = preset.copy()
        self.session = session
        self.options = options
        self.cancel_event = threading.Event()
        self.started_at = 0.0
        self._lock = threading.Lock()
        self._progress_info: Any = None
        self._outcome: tuple[str, Any] | None = None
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
    def _progress(self, info: Any = None, *rest: Any) -> bool:
        with self._lock:
            self._progress_info = info if not rest else (info, *rest)
        return self.cancel_event.is_set()

    def _run(self) -> None:
        try:
            refine = backend.refine_module().refine
            result = refine(self.recordings, self.preset, self.session, self.options,
                            progress=self._progress, cancel=self.cancel_event)
            outcome: tuple[str, Any] = ("done", result)
        except Exception as exc:  # reported in a dialog; never kills the window
            detail = "".join(traceback.format_exception_only(type(exc), exc)).strip()
            outcome = ("failed", detail)
        with self._lock:
            self._outcome = outcome
