"""Run the core refinement off the main thread; the window stays responsive.

The worker calls :func:`core.refine.refine` (the first JIT compile happens here, not on the
main thread), reports its progress through a queued Qt signal and stops when the Cancel
button sets its :class:`threading.Event`.
"""

from __future__ import annotations

import threading
import time
import traceback
from typing import Any

from PySide6 import QtCore

from . import backend


class RefineWorker(QtCore.QThread):
    """One refinement run. Emits ``progressed(info)``, then ``done(result)`` or
    ``failed(message)``."""

    progressed = QtCore.Signal(object)
    done = QtCore.Signal(object)
    failed = QtCore.Signal(str)

    def __init__(self, recordings: list[Any], preset: Any, session: Any, options: Any,
                 parent: QtCore.QObject | None = None) -> None:
        super().__init__(parent)
        self.recordings = list(recordings)
        self.preset = preset.copy()
        self.session = session
        self.options = options
        self.cancel_event = threading.Event()
        self.started_at = 0.0
        self._last_emit = 0.0

    def cancel(self) -> None:
        self.cancel_event.set()

    def _progress(self, info: Any = None, *rest: Any) -> bool:
        now = time.monotonic()
        if now - self._last_emit > 0.05:  # at most 20 updates a second
            self._last_emit = now
            self.progressed.emit(info if not rest else (info, *rest))
        return self.cancel_event.is_set()

    def run(self) -> None:  # runs in the worker thread
        self.started_at = time.monotonic()
        try:
            refine = backend.refine_module().refine
            result = refine(self.recordings, self.preset, self.session, self.options,
                            progress=self._progress, cancel=self.cancel_event)
        except Exception as exc:  # reported in a dialog; never kills the window
            detail = "".join(traceback.format_exception_only(type(exc), exc)).strip()
            self.failed.emit(detail)
            return
        self.done.emit(result)
