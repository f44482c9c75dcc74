"""``coartic gui``: the application object, the first session, ``--screenshot``."""

from __future__ import annotations

import argparse
import os
import sys
import time
from pathlib import Path

import pyqtgraph as pg
from PySide6 import QtWidgets

from core.files import bundled
from core.session import Session

from .document import Document
from .main_thread import collect_garbage_on_the_main_thread
from .main_window import MainWindow
from .user_settings import APP_NAME


def demo_session() -> Path:
    """The bundled demo session (``sessions/demo.json`` beside the package)."""
    return bundled("demo.json")


def application(argv: list[str] | None = None) -> QtWidgets.QApplication:
    """The QApplication (created once), with the names QSettings uses."""
    app = QtWidgets.QApplication.instance()
    if app is None:
        app = QtWidgets.QApplication(argv or [sys.argv[0]])
        # Qt names the application after argv[0] ("main.py" under python -m cli.main,
        # "coartic" as the installed command): one name, so that both find the same recent
        # files and window layout
        app.setOrganizationName(APP_NAME)
        app.setApplicationName(APP_NAME)
    pg.setConfigOptions(antialias=True, background="w", foreground="k")
    collect_garbage_on_the_main_thread()
    return app


def build_window(paths: list[str | Path], *, autosave: bool = True) -> MainWindow:
    """The main window over ``paths``: a session file, or recordings (none = the demo).

    ``autosave=False`` is a non-interactive run (a screenshot, a benchmark): no question is
    asked, and the user's autosaves are neither written nor deleted."""
    win = MainWindow(Document(Session.new()), autosave=autosave, interactive=autosave)
    if not paths:
        demo = demo_session()
        if demo.exists():
            win.open_session(demo)
        else:
            win.show_error("No demo session", f"{demo} is missing; open a session or "
                           "recordings from the File menu.")
    else:
        win.open_paths([str(p) for p in paths])
    return win


def screenshot(win: MainWindow, path: str | Path,
               size: tuple[int, int] = (1600, 1000)) -> Path:
    """Render the window and save it as PNG."""
    win.resize(*size)
    win.show()
    app = QtWidgets.QApplication.instance()
    end = time.monotonic() + 0.5  # what the window does once the events settle (the
    while time.monotonic() < end:  # spectrogram at the view's width, the error tables)
        app.processEvents()
        time.sleep(0.01)
    path = Path(path)
    path.parent.mkdir(parents=True, exist_ok=True)
    if not win.grab().save(str(path), "PNG"):
        raise OSError(f"{path}: could not write the screenshot")
    return path


def main(args: argparse.Namespace) -> int:
    """Run the GUI (``args.paths``, ``args.screenshot``); returns the exit status."""
    paths = list(args.paths or [])
    shot = args.screenshot
    if shot and not os.environ.get("DISPLAY") and not os.environ.get("WAYLAND_DISPLAY"):
        os.environ.setdefault("QT_QPA_PLATFORM", "offscreen")
    app = application()
    win = build_window(paths, autosave=not shot)
    if shot:
        out = screenshot(win, shot)
        print(out)
        win.close()
        return 0
    win.show()
    return int(app.exec())
