"""*File -> Export animation...* from the window: the file field keeps the user's choice, and
after a refinement the rest pose is neutral, as ``coartic synth`` writes it."""

from __future__ import annotations

from pathlib import Path

import pytest
from PySide6 import QtCore, QtWidgets

from tests.gui_support import make_window

pytestmark = pytest.mark.usefixtures("isolated_settings")

_OK = QtWidgets.QDialogButtonBox.StandardButton.Ok


def _type(qtbot, edit: QtWidgets.QLineEdit, text: str) -> None:
    edit.setFocus()
    edit.selectAll()
    qtbot.keyClicks(edit, text)


def _choose(dialog, fmt: str) -> None:
    dialog.format.setCurrentIndex(dialog.format.findData(fmt))


def test_the_file_field_keeps_the_last_file_as_an_absolute_path(qtbot, tmp_path, monkeypatch):
    monkeypatch.chdir(tmp_path)
    win = make_window(qtbot)
    win.doc.session.path = Path("work") / "session.json"  # a session opened by a relative name
    dialog = win.export_animation()
    shown = Path(dialog.out.text())
    assert shown.is_absolute() and shown == tmp_path / "work" / "F01_B01_S01_R01_N.csv"
    (tmp_path / "takes").mkdir()
    chosen = tmp_path / "takes" / "take1.csv"
    _type(qtbot, dialog.out, str(chosen))
    _choose(dialog, "livelink")
    dialog.buttons.button(_OK).click()
    assert not dialog.isVisible(), dialog.message.text()
    assert chosen.exists()
    # the next time: the file chosen, whatever the format's suffix
    again = win.export_animation()
    assert again.out.text() == str(chosen)
    _choose(again, "fap")
    assert again.out.text() == str(chosen.with_suffix(".fap"))
    again.reject()
    # a relative name typed is kept as the absolute file it wrote
    third = win.export_animation()
    _type(qtbot, third.out, "rel.csv")
    third.buttons.button(_OK).click()
    assert (tmp_path / "rel.csv").exists()
    assert win.export_animation().out.text() == str(tmp_path / "rel.csv")
    QtCore.QCoreApplication.processEvents()
