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


def test_after_a_refinement_the_exported_pause_is_the_neutral_face(qtbot, tmp_path):
    """Refine LO and LLO on the HPRC sentence (its session frees the rest target), accept,
    then export the phones typed with long pauses: the pauses are the neutral face, and the
    file is what ``coartic synth`` writes from the accepted preset."""
    from cli.main import main
    from core.labels import REST

    win = make_window(qtbot)
    ref_panel, s = win.refinement, win.refinement.settings
    s.max_iter.setValue(5)
    s.channels["LLO"].setChecked(True)
    qtbot.mouseClick(ref_panel.refine_btn, QtCore.Qt.MouseButton.LeftButton)
    qtbot.waitUntil(lambda: ref_panel.worker is None, timeout=300_000)
    assert win.doc.proposal is not None and win.doc.proposal.ok, ref_panel.refine_status.text()
    qtbot.mouseClick(ref_panel.accept_btn, QtCore.Qt.MouseButton.LeftButton)
    preset = win.doc.preset
    moved = {ch: preset.get(REST, ch, "T") for ch in ("LO", "LLO")}
    assert max(abs(v) for v in moved.values()) > 0.05, moved  # the pauses' level, fitted
    phones = "_:1000 b:80 a:120 m:90 u:150 _:1000"
    synth = win.synthesise()
    synth.typed.setText(phones)
    synth.buttons.button(_OK).click()
    dialog = win.export_animation()
    _choose(dialog, "livelink")
    dialog.fps.setValue(50.0)
    out = tmp_path / "head.csv"
    _type(qtbot, dialog.out, str(out))
    dialog.buttons.button(_OK).click()
    assert not dialog.isVisible(), dialog.message.text()
    rows = out.read_text().splitlines()[1:]
    weights = [[float(v) for v in r.split(",")[2:]] for r in rows]
    t = [k / 50.0 for k in range(len(rows))]
    pause = [w for w, tk in zip(weights, t, strict=True) if tk < 0.3 or tk > 2.14]
    assert len(pause) > 25 and max(max(w) for w in pause) < 1e-4
    assert max(max(w) for w in weights) > 0.3
    preset.save(tmp_path / "accepted.json")
    ref = tmp_path / "cli.csv"
    assert main(["synth", "--preset", str(tmp_path / "accepted.json"), "--phones", phones,
                 "--format", "livelink", "--fps", "50", "--out", str(ref)]) == 0
    assert out.read_text() == ref.read_text()
