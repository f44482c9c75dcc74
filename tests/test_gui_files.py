"""The window and the user's files: autosaves left alone by non-interactive runs, Save As
and the old name's autosave, stale status messages, an undecodable session file.

On the real HPRC demo session (``sessions/hprc.json``) saved to a temporary folder.
"""

from __future__ import annotations

import argparse
import os
import time

import pytest

pytest.importorskip("PySide6")
pytest.importorskip("pytestqt")

from PySide6 import QtWidgets  # noqa: E402

from tests.gui_support import hprc_session, make_window  # noqa: E402

pytestmark = pytest.mark.usefixtures("isolated_settings")


def _no_questions(monkeypatch):
    def question(*args, **kwargs):
        raise AssertionError(f"a modal question was asked: {args[1:3]}")

    monkeypatch.setattr(QtWidgets.QMessageBox, "question", question)


def _session_with_newer_autosave(tmp_path):
    """The HPRC session saved as s.json, and an autosave of it with AH's LO target changed,
    written a minute later."""
    session = hprc_session()
    path = tmp_path / "s.json"
    session.save(path)
    session.preset.set("AH", "LO", "T", 7.25)
    auto = tmp_path / "s.autosave.json"
    session.save(auto)
    t = time.time()
    os.utime(path, (t - 60, t - 60))
    return path, auto


def test_a_non_interactive_window_leaves_a_newer_autosave_alone(qtbot, tmp_path, monkeypatch,
                                                                capsys):
    from gui.app import build_window

    path, auto = _session_with_newer_autosave(tmp_path)
    saved = auto.read_bytes()
    _no_questions(monkeypatch)
    win = build_window([path], autosave=False)
    qtbot.addWidget(win)
    assert win.doc.path == path and win.doc.value("AH", "LO", "T") != 7.25
    err = capsys.readouterr().err
    assert "note:" in err and auto.name in err and "left as it is" in err
    win.panel.rows["T"].spin.setValue(1.5)  # a change, then the autosave timer's call
    assert win.files.autosave() is None
    win.close()
    assert auto.read_bytes() == saved


def test_the_screenshot_command_leaves_a_newer_autosave_alone(tmp_path, monkeypatch, capsys):
    from gui import app

    path, auto = _session_with_newer_autosave(tmp_path)
    saved = auto.read_bytes()
    _no_questions(monkeypatch)
    out = tmp_path / "shot.png"
    assert app.main(argparse.Namespace(paths=[str(path)], screenshot=str(out))) == 0
    assert out.stat().st_size > 10_000
    assert auto.read_bytes() == saved


def test_save_as_removes_the_autosave_of_the_old_name(qtbot, tmp_path, monkeypatch):
    win = make_window(qtbot)
    first, second = tmp_path / "first.json", tmp_path / "second.json"
    assert win.files.save_to(first)
    win.doc.select("AH", "LO")
    win.panel.rows["T"].spin.setValue(2.5)
    auto = win.files.autosave()
    assert auto == tmp_path / "first.autosave.json" and auto.exists()
    assert win.files.save_to(second)
    assert not auto.exists()
    # the original opens without offering to recover what was saved elsewhere
    _no_questions(monkeypatch)
    win2 = make_window(qtbot, recordings=[])
    assert win2.open_session(first) and not win2.isWindowModified()


def test_the_status_line_drops_stale_messages_after_undo_and_redo(qtbot, tmp_path):
    win = make_window(qtbot)
    doc = win.doc
    doc.select("AH", "LO")
    win.panel.rows["T"].spin.setValue(2.5)
    assert win.files.export_preset(tmp_path / "p.json")
    assert win.status.currentMessage().startswith("preset written to")
    doc.undo_stack.undo()
    assert win.status.currentMessage() == ""
    assert win.files.save_to(tmp_path / "s.json")
    assert win.status.currentMessage().startswith("saved")
    doc.undo_stack.redo()
    assert win.status.currentMessage() == ""


def _latin1_session(tmp_path):
    """The HPRC session file with one Latin-1 byte (not UTF-8) in the model's variant."""
    session = hprc_session()
    good = tmp_path / "good.json"
    session.save(good)
    data = good.read_bytes()
    assert b'"monotone"' in data
    bad = tmp_path / "latin1.json"
    bad.write_bytes(data.replace(b'"monotone"', b'"monoton\xe9"', 1))
    return bad


def test_a_latin1_session_from_the_file_menu_gives_a_dialog_and_keeps_the_session(
        qtbot, tmp_path, monkeypatch):
    bad = _latin1_session(tmp_path)
    win = make_window(qtbot)
    doc, session, preset = win.doc, win.doc.session, win.doc.preset.to_json()
    monkeypatch.setattr(QtWidgets.QFileDialog, "getOpenFileName",
                        lambda *a, **k: (str(bad), ""))
    win.action_set["open"].trigger()
    box = win.messages.last
    assert box is not None and box.isVisible()
    assert box.icon() == QtWidgets.QMessageBox.Icon.Warning
    assert bad.name in box.informativeText()
    assert win.doc is doc and doc.session is session and doc.preset.to_json() == preset
    box.accept()
    # dropped on the window, or given on the command line: the same
    win.open_paths([bad])
    assert win.messages.last is not box and bad.name in win.messages.last.informativeText()
    assert doc.session is session


def test_opening_sessions_resets_the_one_document_in_place(qtbot, tmp_path):
    from PySide6 import QtCore

    session = hprc_session()
    path = tmp_path / "s.json"
    session.save(path)
    win = make_window(qtbot)
    doc = win.doc
    changed = QtCore.SIGNAL("changed(QString,QString)")
    listeners = doc.receivers(changed)
    win.panel.rows["T"].spin.setValue(4.0)
    for _ in range(2):
        assert win.open_session(path)
        assert win.doc is doc and doc.path == path and doc.undo_stack.count() == 0
        assert not win.isWindowModified() and doc.receivers(changed) == listeners
    assert [m.title() for m in win.menus.values()].count("&Edit") == 1
    assert win.action_set["undo"] in win.menus["&Edit"].actions()
    assert not win.action_set["undo"].isEnabled()
    win.panel.rows["T"].spin.setValue(4.5)
    assert win.action_set["undo"].isEnabled()
    win.action_set["undo"].trigger()
    assert not win.isWindowModified()


def test_the_application_has_one_name_however_it_is_started(tmp_path):
    """QSettings (recent files, layout) follow the application's name; Qt takes it from
    argv[0], which is "main.py" under ``python -m cli.main``."""
    import subprocess
    import sys

    code = ("from gui.app import application; "
            "a = application(['/somewhere/cli/main.py']); "
            "print(a.organizationName(), a.applicationName())")
    env = {**os.environ, "QT_QPA_PLATFORM": "offscreen"}
    out = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True,
                         env=env, timeout=120, check=True)
    assert out.stdout.split() == ["coartic", "coartic"]
