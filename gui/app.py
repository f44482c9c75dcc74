"""``coartic gui``: the application object, the first session, ``--screenshot``."""

from __future__ import annotations

import argparse
import os
import sys
from pathlib import Path
from typing import Any

APP_NAME = "coartic"


def demo_session() -> Path:
    """The bundled demo session (``sessions/demo.json`` beside the package)."""
    import core

    # core.__file__ is None when the editable install exposes core as a namespace package
    pkg = Path(core.__file__).parent if core.__file__ else Path(next(iter(core.__path__)))
    return pkg.resolve().parent / "sessions" / "demo.json"


def collect_garbage_on_the_main_thread() -> None:
    """Move Python's cyclic garbage collection onto the GUI thread (once per application).

    Collected in the refinement thread, a Qt object left in a reference cycle would be
    destroyed there: Qt then holds its connection lock while PySide waits for the GIL that
    the main thread holds, and both stop. pyqtgraph's collector disables automatic
    collection and collects on a main-thread timer instead.
    """
    from pyqtgraph.util.garbage_collector import GarbageCollector
    from PySide6 import QtWidgets

    app = QtWidgets.QApplication.instance()
    if app is not None and getattr(app, "_coartic_gc", None) is None:
        app._coartic_gc = GarbageCollector(interval=0.5)


def application(argv: list[str] | None = None) -> Any:
    """The QApplication (created once), with the names QSettings uses."""
    from PySide6 import QtWidgets

    app = QtWidgets.QApplication.instance()
    if app is None:
        app = QtWidgets.QApplication(argv or [sys.argv[0]])
    if not app.organizationName():
        app.setOrganizationName(APP_NAME)
    if not app.applicationName():
        app.setApplicationName(APP_NAME)
    import pyqtgraph as pg

    pg.setConfigOptions(antialias=True, background="w", foreground="k")
    collect_garbage_on_the_main_thread()
    return app


def build_window(paths: list[str | Path], *, autosave: bool = True,
                 ask_recover: bool = True) -> Any:
    """The main window over ``paths``: a session file, or recordings (none = the demo)."""
    from . import backend
    from .document import Document
    from .main_window import MainWindow

    win = MainWindow(Document(backend.new_session()), autosave=autosave)
    if not paths:
        demo = demo_session()
        if demo.exists():
            win.open_session(demo, ask_recover=ask_recover)
        else:
            win.show_error("No demo session", f"{demo} is missing; open a session or "
                           "recordings from the File menu.")
    else:
        win.open_paths([str(p) for p in paths])
    return win


def screenshot(win: Any, path: str | Path, size: tuple[int, int] = (1600, 1000)) -> Path:
    """Render the window and save it as PNG."""
    from PySide6 import QtWidgets

    win.resize(*size)
    win.show()
    app = QtWidgets.QApplication.instance()
    for _ in range(5):
        app.processEvents()
    path = Path(path)
    path.parent.mkdir(parents=True, exist_ok=True)
    if not win.grab().save(str(path), "PNG"):
        raise OSError(f"{path}: could not write the screenshot")
    return path


def main(args: argparse.Namespace) -> int:
    """Run the GUI (``args.paths``, ``args.screenshot``); returns the exit status."""
    paths = list(getattr(args, "paths", None) or [])
    shot = getattr(args, "screenshot", None)
    if shot and not os.environ.get("DISPLAY") and not os.environ.get("WAYLAND_DISPLAY"):
        os.environ.setdefault("QT_QPA_PLATFORM", "offscreen")
    app = application()
    win = build_window(paths, autosave=not shot, ask_recover=not shot)
    if shot:
        out = screenshot(win, shot)
        print(out)
        win.doc.undo_stack.setClean()
        win.close()
        return 0
    win.show()
    return int(app.exec())
