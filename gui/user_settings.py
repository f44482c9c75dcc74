"""The user's own settings (recent files, window geometry, the last export file): kept by
Qt per user, never inside a session."""

from __future__ import annotations

from PySide6 import QtCore

APP_NAME = "coartic"


def settings() -> QtCore.QSettings:
    """The user's settings store (the application's names, else ``coartic``)."""
    app = QtCore.QCoreApplication.instance()
    org = (app.organizationName() if app else "") or APP_NAME
    name = (app.applicationName() if app else "") or APP_NAME
    return QtCore.QSettings(QtCore.QSettings.Format.IniFormat,
                            QtCore.QSettings.Scope.UserScope, org, name)
