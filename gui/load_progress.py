"""Recordings loaded off the GUI thread, with a progress bar and Cancel in the status bar.

Opening a session of many recordings, *Add Folder…* and *Open EMU Database…* read their
recordings in a worker thread (:class:`gui.refine_worker.RefineWorker`, which never touches
Qt off the main thread). The status bar says what is loaded, with a bar of "n of N" and a
Cancel button; Cancel stops the load between two recordings, and then nothing it read is used: the
session stays as it was. One load runs at a time. A window that does not interact (a
screenshot, a benchmark) loads at once instead, so that what it shows is complete.
"""

from __future__ import annotations

from collections.abc import Callable, Mapping
from typing import Any

from PySide6 import QtCore, QtWidgets

from core.errors import Progress

from .document import Document
from .refine_worker import RefineWorker

#: what runs in the worker thread: it reports through the :data:`core.errors.Progress` it
#: gets and returns what ``on_done`` receives on the main thread
LoadJob = Callable[[Progress], Any]


class LoadProgress(QtCore.QObject):
    """The window's one background load and its status-bar progress (hidden when idle)."""

    #: a load ended: True when it was completed, False when cancelled or failed
    ended = QtCore.Signal(bool)

    def __init__(self, window: QtWidgets.QMainWindow, doc: Document,
                 background: bool = True) -> None:
        super().__init__(window)
        self.doc = doc
        #: False (a screenshot, a benchmark): a load runs at once, on this thread
        self.background = background
        self.worker: RefineWorker | None = None
        self.label = QtWidgets.QLabel()
        self.bar = QtWidgets.QProgressBar()
        self.bar.setMaximumWidth(220)
        self.bar.setFormat("%v of %m")
        self.cancel_btn = QtWidgets.QPushButton("Cancel")
        self.cancel_btn.setToolTip("stop loading: the session stays as it was")
        self.cancel_btn.clicked.connect(self.cancel)
        status = window.statusBar()
        for w in (self.label, self.bar, self.cancel_btn):
            status.addPermanentWidget(w)
            w.hide()
        self._what = ""
        self._on_done: Callable[[Any], object] | None = None
        self._on_failed: Callable[[str], object] | None = None

    def running(self) -> bool:
        return self.worker is not None

    def start(self, what: str, job: LoadJob, on_done: Callable[[Any], object],
              on_failed: Callable[[str], object]) -> bool:
        """Run ``job`` in the worker thread, then ``on_done(result)`` (or ``on_failed(text)``
        when it raised) on the main thread; nothing after a Cancel. False (and nothing
        runs) while another load runs."""
        if self.worker is not None:
            return False
        if not self.background:
            try:
                result = job(lambda _done, _total: False)
            except Exception as exc:  # reported in a dialog; never kills the window
                on_failed(f"{type(exc).__name__}: {exc}")
            else:
                on_done(result)
            self.ended.emit(True)
            return True
        self._what, self._on_done, self._on_failed = what, on_done, on_failed
        worker = RefineWorker(lambda report, _cancel: job(
            lambda done, total: report({"done": done, "total": total})), self.doc.session, self)
        worker.progressed.connect(self._progressed)
        worker.done.connect(self._done)
        worker.failed.connect(self._failed)
        self.worker = worker
        self._show(0, 0)
        for w in (self.label, self.bar, self.cancel_btn):
            w.show()
        worker.start()
        return True

    def cancel(self) -> None:
        """Stop the load (it ends at the next recording; what it read is dropped)."""
        if self.worker is not None:
            self.worker.cancel()
            self.label.setText(f"{self._what}: cancelling\u2026")
            self.cancel_btn.setEnabled(False)

    def wait(self, timeout_ms: int = 5000) -> bool:
        """Wait for the worker thread to end (without processing events)."""
        return self.worker is None or self.worker.wait(timeout_ms)

    # -- main thread, from the worker's signals ------------------------------------------
    def _show(self, done: int, total: int) -> None:
        if total:
            self.bar.setRange(0, total)
            self.bar.setValue(done)
            self.label.setText(f"{self._what}\u2026")  # the bar says n of N
        else:  # still looking for the files: a busy bar
            self.bar.setRange(0, 0)
            self.label.setText(f"{self._what}: looking for recordings\u2026")

    def _progressed(self, info: Mapping[str, int]) -> None:
        if self.worker is not None and not self.worker.cancel_event.is_set():
            self._show(int(info["done"]), int(info["total"]))

    def _end(self) -> tuple[bool, Callable[[Any], object] | None,
                            Callable[[str], object] | None]:
        worker, self.worker = self.worker, None
        cancelled = worker is None or worker.cancel_event.is_set()
        for w in (self.label, self.bar, self.cancel_btn):
            w.hide()
        self.cancel_btn.setEnabled(True)
        if worker is not None:
            worker.deleteLater()
        return cancelled, self._on_done, self._on_failed

    def _done(self, result: Any) -> None:
        cancelled, on_done, _ = self._end()
        if cancelled:
            self._said_cancelled()
        elif on_done is not None:
            on_done(result)
        self.ended.emit(not cancelled)

    def _failed(self, text: str) -> None:
        cancelled, _, on_failed = self._end()
        if cancelled:
            self._said_cancelled()
        elif on_failed is not None:
            on_failed(text)
        self.ended.emit(False)

    def _said_cancelled(self) -> None:
        window = self.parent()
        if isinstance(window, QtWidgets.QMainWindow):
            window.statusBar().showMessage(f"{self._what}: cancelled; the session is as it "
                                           "was", 8000)
