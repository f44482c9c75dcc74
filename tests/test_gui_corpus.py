"""Corpora in the window: File -> Add Folder... and Open EMU Database... through their dialog
(role, speaker pattern), one undo step, one message naming the problems; recordings read off
the GUI thread with a progress bar and a Cancel that leaves the session as it was.

On copies of the bundled recordings in temporary folders (HPRC's F01_... names for the
speaker pattern, the bundled EMU bundle in a database of two sessions)."""

from __future__ import annotations

import os

import pytest

pytest.importorskip("PySide6")
pytest.importorskip("pytestqt")

from PySide6 import QtCore, QtWidgets  # noqa: E402

from core.session import Session  # noqa: E402
from tests.gui_support import make_window  # noqa: E402
from tests.paths import HPRC, MOCHA  # noqa: E402
from tests.test_corpus import _emu_database, _mocha_copy  # noqa: E402

pytestmark = pytest.mark.usefixtures("isolated_settings")
HPRC_PATTERN = r"^([FM]\d+)_"
LEFT = QtCore.Qt.MouseButton.LeftButton


def _hprc_copies(folder, names):
    """Hard links of the HPRC recording under ``folder`` (each a file of its own path)."""
    folder.mkdir(parents=True, exist_ok=True)
    for name in names:
        os.link(HPRC, folder / name)
    return folder


def _speakers_folder(tmp_path):
    """F01 twice, M02 once, a MOCHA recording (no speaker in its name) and a text file."""
    folder = _hprc_copies(tmp_path / "corpus", ["F01_B01_S01_R01_N.mat",
                                                "F01_B01_S01_R02_N.mat",
                                                "M02_B01_S01_R01_N.mat"])
    _mocha_copy(folder / "mocha")
    (folder / "notes.txt").write_text("read me\n")
    return folder


def _dialog(qtbot, win, action):
    win.action_set[action].trigger()
    dialog = win.files.corpus.dialog
    qtbot.waitUntil(dialog.isVisible)
    return dialog


def _confirm(qtbot, dialog):
    qtbot.mouseClick(dialog.buttons.button(QtWidgets.QDialogButtonBox.StandardButton.Ok),
                     LEFT)


def _wait_loaded(qtbot, win):
    qtbot.waitUntil(lambda: not win.files.corpus.loads.running(), timeout=60_000)


def test_add_folder_takes_roles_and_speakers_from_the_dialog_as_one_undo_step(qtbot,
                                                                              tmp_path):
    win = make_window(qtbot)
    before = [r.id for r in win.doc.refs]
    steps = win.doc.undo_stack.count()
    dialog = _dialog(qtbot, win, "add_folder")
    dialog.folder.clear()
    qtbot.keyClicks(dialog.folder, str(_speakers_folder(tmp_path)))
    dialog.role.setCurrentText("validate")
    qtbot.keyClicks(dialog.pattern, HPRC_PATTERN)
    _confirm(qtbot, dialog)
    _wait_loaded(qtbot, win)
    added = {r.name: (r.role, r.speaker) for r in win.doc.refs[len(before):]}
    assert added == {"F01_B01_S01_R01_N.mat": ("validate", "F01"),
                     "F01_B01_S01_R02_N.mat": ("validate", "F01"),
                     "M02_B01_S01_R01_N.mat": ("validate", "M02"),
                     MOCHA.name: ("validate", None)}
    assert win.doc.undo_stack.count() == steps + 1 and win.doc.current == len(before)
    assert "added 4 recording(s)" in win.statusBar().currentMessage()
    # the pattern missed the MOCHA file: said, naming it; the rest is in
    box = win.messages.last
    assert box.text() == "Some recordings were not added"
    assert "does not match 1 of 4" in box.informativeText() and MOCHA.name in \
        box.informativeText()
    win.doc.undo_stack.undo()
    assert [r.id for r in win.doc.refs] == before
    win.doc.undo_stack.redo()
    assert len(win.doc.refs) == len(before) + 4


def test_open_emu_database_names_the_broken_bundles_and_loads_the_rest(qtbot, tmp_path):
    win = make_window(qtbot, recordings=[])
    db = _emu_database(tmp_path)
    dialog = _dialog(qtbot, win, "open_emu")
    qtbot.keyClicks(dialog.folder, str(db))
    _confirm(qtbot, dialog)
    _wait_loaded(qtbot, win)
    assert {r.speaker for r in win.doc.refs} == {"spk1", "spk2"} and len(win.doc.refs) == 2
    text = win.messages.last.informativeText()
    assert "empty_bndl" in text and "cut_bndl" in text
    # an empty session started from the default preset, in the same undo step
    assert win.doc.preset.phonemes and win.doc.undo_stack.count() == 1
    win.doc.undo_stack.undo()
    assert win.doc.refs == [] and not win.doc.preset.phonemes
    win.doc.undo_stack.redo()
    # the same database again: every bundle already in the session, said, nothing added
    win.files.corpus.add_folder(db)
    _wait_loaded(qtbot, win)
    box = win.messages.last
    assert box.text() == "No recordings added" and box.informativeText().count(
        "already in the session") == 2
    assert len(win.doc.refs) == 2 and win.doc.undo_stack.count() == 1


def test_the_dialog_refuses_what_it_cannot_take_and_stays_open(qtbot, tmp_path):
    win = make_window(qtbot, recordings=[])
    plain = _speakers_folder(tmp_path)
    dialog = _dialog(qtbot, win, "open_emu")
    for folder, pattern, said in ((tmp_path / "nowhere", "", "not a folder"),
                                  (plain, "", "not an EMU database"),
                                  (_emu_database(tmp_path), "([F", "is not a regular")):
        dialog.folder.setText(str(folder))
        dialog.pattern.setText(pattern)
        _confirm(qtbot, dialog)
        assert said in dialog.problem.text() and dialog.isVisible()
        assert not win.files.corpus.loads.running()
    dialog.reject()
    # a folder without recordings: one message naming it, nothing added
    empty = tmp_path / "empty"
    empty.mkdir()
    (empty / "a.txt").write_text("x")
    win.files.corpus.add_folder(empty)
    _wait_loaded(qtbot, win)
    assert "no recordings in this folder" in win.messages.last.informativeText()
    assert win.doc.undo_stack.count() == 0


@pytest.fixture
def big_session(tmp_path):
    """A saved session of 120 recordings: hard links of the HPRC recording."""
    folder = _hprc_copies(tmp_path / "ema", [f"F01_B01_S01_R{k:03d}_N.mat"
                                             for k in range(120)])
    s = Session.new()
    for p in sorted(folder.iterdir()):
        s.add_recording(p)
    path = tmp_path / "sessions" / "big.json"
    path.parent.mkdir()
    s.save(path)
    return path


def _progress_seen(win):
    seen: list[int] = []
    win.files.corpus.loads.bar.valueChanged.connect(seen.append)
    return seen


def test_a_big_session_loads_in_the_background_and_cancel_keeps_the_open_one(
        qtbot, big_session):
    win = make_window(qtbot)
    before = [r.id for r in win.doc.refs]
    loads = win.files.corpus.loads
    seen = _progress_seen(win)
    assert win.files.open_session(big_session)
    assert loads.running() and loads.cancel_btn.isVisible()
    qtbot.waitUntil(lambda: loads.bar.value() >= 3, timeout=30_000)
    assert loads.bar.maximum() == 120 and loads.bar.text().endswith("of 120")
    qtbot.mouseClick(loads.cancel_btn, LEFT)
    _wait_loaded(qtbot, win)
    assert [r.id for r in win.doc.refs] == before and win.doc.path is None
    assert not loads.bar.isVisible() and "cancelled" in win.statusBar().currentMessage()
    assert seen and seen[-1] < 120
    # again, to the end: every recording, the progress climbing through the way
    seen.clear()
    assert win.files.open_session(big_session)
    _wait_loaded(qtbot, win)
    assert len(win.doc.refs) == 120 and win.doc.path == big_session
    assert seen == sorted(seen) and seen[-1] == 120 and len(set(seen)) > 2


def test_add_folder_of_many_recordings_cancelled_adds_nothing(qtbot, tmp_path):
    folder = _hprc_copies(tmp_path / "many", [f"M03_B01_S01_R{k:03d}_N.mat"
                                              for k in range(120)])
    win = make_window(qtbot)
    before, steps = [r.id for r in win.doc.refs], win.doc.undo_stack.count()
    loads = win.files.corpus.loads
    assert win.files.corpus.add_folder(folder)
    assert not win.files.corpus.add_folder(folder)  # one load at a time
    qtbot.waitUntil(lambda: loads.bar.value() >= 3, timeout=30_000)
    win.action_set["side_panels"].trigger()  # the window answers meanwhile
    assert not win.docks["recordings"].isVisible()
    qtbot.mouseClick(loads.cancel_btn, LEFT)
    _wait_loaded(qtbot, win)
    assert [r.id for r in win.doc.refs] == before and win.doc.undo_stack.count() == steps


def test_relink_finds_the_moved_recordings_as_one_undo_step_and_names_the_rest(qtbot,
                                                                                tmp_path):
    from tests.test_session_paths import _moved_study

    moved, path = _moved_study(tmp_path)
    (moved / MOCHA.name).write_bytes(b"changed")  # not the recording the session holds
    win = make_window(qtbot)
    win.action_set["relink"].trigger()  # nothing missing: said, nothing asked
    assert "nothing to relink" in win.statusBar().currentMessage()
    assert win.files.open_session(path)
    assert win.doc.recordings == [] and len(win.doc.problems) == 2
    assert win.files.corpus.relink(tmp_path / "elsewhere")
    _wait_loaded(qtbot, win)
    assert [r.name for r in win.doc.refs] == [HPRC.name]
    assert win.doc.refs[0].path == f"../../elsewhere/data/ema/{HPRC.name}"
    box = win.messages.last
    assert box.text() == "Some recordings were not found again"
    assert MOCHA.name in box.informativeText() and "checksum" in box.informativeText()
    assert win.doc.undo_stack.count() == 1 and win.files.is_modified()
    rows = win.recordings.proxy.rowCount()
    win.doc.undo_stack.undo()
    assert win.doc.recordings == [] and win.recordings.proxy.rowCount() == 0
    assert win.doc.session.recordings[0].path == f"../ema/{HPRC.name}"
    win.doc.undo_stack.redo()
    assert len(win.doc.recordings) == rows == 1
    # saved and opened again: it is found where it was relinked to
    assert win.files.save()
    assert Session.load(path).load_all()[0][0][0].path.endswith(f"data/ema/{HPRC.name}")


def test_a_folder_dropped_on_the_window_is_added_as_add_folder_adds_it(qtbot, tmp_path):
    from PySide6 import QtGui

    folder = _hprc_copies(tmp_path / "dropped", ["F05_B01_S01_R01_N.mat"])
    win = make_window(qtbot, recordings=[])
    mime = QtCore.QMimeData()
    mime.setUrls([QtCore.QUrl.fromLocalFile(str(folder))])
    win.dropEvent(QtGui.QDropEvent(QtCore.QPointF(win.rect().center()),
                                   QtCore.Qt.DropAction.CopyAction, mime, LEFT,
                                   QtCore.Qt.KeyboardModifier.NoModifier))
    _wait_loaded(qtbot, win)
    assert [r.name for r in win.doc.refs] == ["F05_B01_S01_R01_N.mat"]
    assert win.doc.undo_stack.count() == 1


def test_a_window_that_does_not_interact_adds_a_folder_at_once(qtbot, tmp_path):
    from gui.app import build_window

    folder = _hprc_copies(tmp_path / "shot", ["F06_B01_S01_R01_N.mat", "F06_B01_S01_R02_N.mat"])
    win = build_window([folder], autosave=False)  # as --screenshot opens it
    qtbot.addWidget(win)
    assert sorted(r.name for r in win.doc.refs) == ["F06_B01_S01_R01_N.mat",
                                                    "F06_B01_S01_R02_N.mat"]
    assert not win.files.corpus.loads.running() and not win.files.corpus.loads.bar.isVisible()


def test_an_edit_made_while_a_session_loads_is_not_lost_without_asking(qtbot, big_session,
                                                                       monkeypatch):
    asked = []

    def question(*args, **kwargs):
        asked.append(args[1])
        return QtWidgets.QMessageBox.StandardButton.Cancel

    monkeypatch.setattr(QtWidgets.QMessageBox, "question", question)
    win = make_window(qtbot)
    assert win.files.open_session(big_session) and asked == []  # nothing changed yet
    win.doc.select("AH", "LO")
    win.panel.rows["T"].spin.setValue(win.doc.value("AH", "LO", "T") + 1.5)
    edited = win.doc.value("AH", "LO", "T")
    _wait_loaded(qtbot, win)
    assert asked == ["Unsaved changes"]  # Cancel: the session being edited stays
    assert win.doc.path is None and win.doc.value("AH", "LO", "T") == edited
    assert "not opened" in win.statusBar().currentMessage()
