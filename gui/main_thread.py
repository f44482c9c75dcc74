"""Python's cyclic garbage collection on the GUI thread (once per application)."""

from __future__ import annotations

from pyqtgraph.util.garbage_collector import GarbageCollector
from PySide6 import QtWidgets

_collector: GarbageCollector | None = None


def collect_garbage_on_the_main_thread() -> None:
    """Move Python's cyclic garbage collection onto the GUI thread (once per application).

    Collected in the refinement thread, a Qt object left in a reference cycle would be
    destroyed there: Qt then holds its connection lock while PySide waits for the GIL that
    the main thread holds, and both stop. pyqtgraph's collector disables automatic
    collection and collects on a main-thread timer instead.
    """
    global _collector
    if _collector is None and QtWidgets.QApplication.instance() is not None:
        _collector = GarbageCollector(interval=0.5)
