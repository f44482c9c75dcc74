"""Shared fixtures: the bundled recordings and demo sessions, loaded once per test run, and
for the GUI tests settings and data folders that are never the user's.

Qt is imported by the GUI fixtures only, so the rest of the suite never loads it.
"""

from __future__ import annotations

from pathlib import Path

import pytest

from tests.paths import DEMO_PRESET, HPRC_SESSION


@pytest.fixture(scope="session")
def demo_preset():
    from core.preset import Preset

    return Preset.load(DEMO_PRESET)


@pytest.fixture(scope="session")
def hprc_session():
    """sessions/hprc.json (the HPRC sentence alone). Treat as read-only: copy to change."""
    from core.session import Session

    return Session.load(HPRC_SESSION)


@pytest.fixture(scope="session")
def hprc_recording(hprc_session):
    recs, problems = hprc_session.load_recordings()
    assert not problems, problems
    return recs[0]


@pytest.fixture
def isolated_settings(tmp_path: Path, qapp, monkeypatch: pytest.MonkeyPatch) -> Path:
    """QSettings and data folders in a temporary place (never the user's); questions (save
    changes? recover?) answered "discard"/"no" unless a test says otherwise."""
    from PySide6 import QtCore, QtWidgets

    monkeypatch.setattr(QtWidgets.QMessageBox, "question",
                        lambda *a, **k: QtWidgets.QMessageBox.StandardButton.Discard)
    QtCore.QStandardPaths.setTestModeEnabled(True)
    QtCore.QSettings.setPath(QtCore.QSettings.Format.IniFormat,
                             QtCore.QSettings.Scope.UserScope, str(tmp_path / "settings"))
    qapp.setOrganizationName("coartic-test")
    qapp.setApplicationName("coartic-test")
    return tmp_path
