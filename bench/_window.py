"""The main window as the GUI benchmarks open it: offscreen, shown, with settings of its own
(so that a benchmark never reads or writes the user's recent files and layout)."""

from __future__ import annotations

import tempfile
from typing import Any


def offscreen_window(paths: list[str], width: int, height: int, tag: str,
                     **build: Any) -> tuple[Any, Any]:
    """(application, window) over ``paths`` (none = the demo session), shown at
    ``width`` x ``height`` with its first events processed; ``build``: more arguments of
    :func:`gui.app.build_window`."""
    from PySide6 import QtCore

    from gui.app import application, build_window

    app = application()
    QtCore.QSettings.setPath(QtCore.QSettings.Format.IniFormat,
                             QtCore.QSettings.Scope.UserScope,
                             tempfile.mkdtemp(prefix=f"coartic-{tag}-"))
    app.setOrganizationName(f"coartic-{tag}")
    win = build_window(paths, autosave=False, **build)
    win.resize(width, height)
    win.show()
    for _ in range(5):
        app.processEvents()
    return app, win
