"""The mouth preview, *Synthesise from phones* and *Export animation*, on the bundled HPRC
sentence ("the birch canoe ...": ``sp DH AH0 B ER1 CH ...``) under its demo session."""

from __future__ import annotations

import numpy as np
import pytest

pytest.importorskip("PySide6")
pytest.importorskip("pytestqt")

from PySide6 import QtCore, QtGui, QtWidgets  # noqa: E402

from cli.main import main  # noqa: E402
from core.mouth import NEUTRAL, mouth_shape  # noqa: E402
from core.params import CHANNELS  # noqa: E402
from core.session import Session  # noqa: E402
from gui.commands import SetParam  # noqa: E402
from gui.curves import data_at, model_at  # noqa: E402
from gui.mouth_preview import OPENING_COLOR  # noqa: E402
from tests.gui_support import hprc_recording, make_window  # noqa: E402

pytestmark = pytest.mark.usefixtures("isolated_settings")

PHONES = "_:200 b:80 a:120 zz:90 m:70 i:110 zz:60 _:200"


def _birch() -> tuple[float, float]:
    """Mid-times of the /b/ of "birch" and of the vowel after it (ER1)."""
    phones = hprc_recording().phones
    k = next(i for i, s in enumerate(phones) if s.label == "B")
    assert phones[k + 1].label == "ER1"
    return phones[k].mid, phones[k + 1].mid


# -- the geometry, without Qt ------------------------------------------------------------------
def test_the_contours_follow_the_recorded_channels_at_b_and_er():
    rec = hprc_recording()
    for t in _birch():
        d = data_at(rec, t)
        assert set(d) == set(CHANNELS)
        shape = mouth_shape(d)
        opening = max(0.0, NEUTRAL.opening_mm + d["LO"])
        assert shape.opening_mm == pytest.approx(opening)
        centre = np.abs(shape.opening[:, 0]) < 1e-9
        assert np.ptp(shape.opening[centre, 1]) == pytest.approx(opening)
        assert np.ptp(shape.lips[:, 0]) == pytest.approx(NEUTRAL.width_mm + d["LW"])
        ux, uy = shape.upper_edge
        lx, ly = shape.lower_edge
        assert ux == pytest.approx(NEUTRAL.edge_x_mm + d["ULP"])
        assert lx == pytest.approx(NEUTRAL.edge_x_mm + d["LLP"])
        assert shape.chin[1] == pytest.approx(NEUTRAL.chin_y_mm - d["JO"])
        gap = NEUTRAL.opening_mm + d["ULO"] - d["LLO"]
        assert uy - ly == pytest.approx(max(0.0, gap))
        assert [uy, ux] in shape.upper_lip[:, ::-1].tolist()
    b, er = (mouth_shape(data_at(rec, t)) for t in _birch())
    assert b.opening_mm == 0.0 < er.opening_mm  # the lips close for /b/, open for the vowel


def test_a_missing_channel_is_drawn_at_rest():
    rest = mouth_shape({})
    assert mouth_shape({"LO": float("nan")}).opening_mm == rest.opening_mm
    assert mouth_shape({"LW": 4.0}).width_mm == NEUTRAL.width_mm + 4.0


# -- the preview ---------------------------------------------------------------------------------
def _opening_px(win, view) -> int:
    """Pixels of the mouth opening's colour down the middle of a frontal view, as drawn."""
    widget = win.mouth.view
    img = widget.grab().toImage()
    rect = widget.mapFromScene(view.frontal.sceneBoundingRect()).boundingRect()
    x = rect.center().x()
    return sum(QtGui.QColor(img.pixel(x, y)) == OPENING_COLOR
               for y in range(max(rect.top(), 0), min(rect.bottom(), img.height())))


def test_the_preview_opens_the_mouth_after_the_b_of_birch(qtbot):
    win = make_window(qtbot)
    assert win.mouth.isVisible()
    b, er = _birch()
    win.doc.set_cursor(b)
    qtbot.wait(10)
    closed = (_opening_px(win, win.mouth.model_view), _opening_px(win, win.mouth.data_view))
    win.doc.set_cursor(er)
    qtbot.wait(10)
    opened = (_opening_px(win, win.mouth.model_view), _opening_px(win, win.mouth.data_view))
    assert closed == (0, 0), closed  # both mouths closed for /b/
    assert opened[0] > 3 and opened[1] > 3, opened
    # the drawn openings keep the proportion of the millimetres
    rec = win.doc.recording
    mm = [NEUTRAL.opening_mm + model_at(win.doc.preset, rec, er, ["LO"])["LO"],
          NEUTRAL.opening_mm + data_at(rec, er)["LO"]]
    assert opened[1] / opened[0] == pytest.approx(mm[1] / mm[0], rel=0.25)
    assert "ER1" in win.mouth.time_label.text()
    assert win.mouth.note.text() == ""  # HPRC has every channel


def test_the_preview_follows_the_cursor_while_scrubbing(qtbot):
    win = make_window(qtbot)
    seen = []
    win.doc.cursorMoved.connect(seen.append)
    b, er = _birch()
    win.mouth.slider.setValue(round(b * 1000))
    px_b = _opening_px(win, win.mouth.data_view)
    win.mouth.slider.setValue(round(er * 1000))
    px_er = _opening_px(win, win.mouth.data_view)
    assert seen == [pytest.approx(round(b * 1000) / 1000), pytest.approx(round(er * 1000) / 1000)]
    assert px_b < px_er
    win.doc.set_cursor(99.0)  # clamped to the recording
    assert win.doc.cursor_time == pytest.approx(win.doc.recording.end)
    assert win.mouth.slider.value() == round(win.doc.recording.end * 1000)
    n = len(seen)
    win.doc.set_cursor(99.0)
    assert len(seen) == n  # no move, no signal


def test_the_model_mouth_follows_a_value_change_and_the_recorded_one_stays(qtbot):
    win = make_window(qtbot)
    b, er = _birch()
    win.doc.set_cursor(er)
    qtbot.wait(10)
    before = (_opening_px(win, win.mouth.model_view), _opening_px(win, win.mouth.data_view))
    win.doc.select("ER", "LO")
    spin = win.panel.rows["T"].spin
    spin.setFocus()
    spin.selectAll()
    qtbot.keyClicks(spin, f"{win.doc.value('ER', 'LO', 'T') + 8:.2f}")
    qtbot.keyClick(spin, QtCore.Qt.Key.Key_Return)
    # the preview follows value changes within a few tens of milliseconds
    qtbot.waitUntil(lambda: _opening_px(win, win.mouth.model_view) > before[0] + 2,
                    timeout=2000)
    assert _opening_px(win, win.mouth.data_view) == before[1]
    win.doc.undo_stack.undo()
    qtbot.waitUntil(lambda: _opening_px(win, win.mouth.model_view) == before[0], timeout=2000)


def test_the_recorded_mouth_comes_back_when_a_removed_recording_does(qtbot):
    win = make_window(qtbot)
    win.doc.set_cursor(win.doc.recording.t0)  # the lips are apart there (+5.5 mm)
    qtbot.wait(10)
    shown = _opening_px(win, win.mouth.data_view)
    win.recordings.remove_current()
    qtbot.wait(10)
    at_rest = _opening_px(win, win.mouth.data_view)
    assert at_rest < shown  # no recording: drawn at rest
    win.doc.undo_stack.undo()  # the same recording at the same instant comes back
    qtbot.waitUntil(lambda: _opening_px(win, win.mouth.data_view) == shown, timeout=2000)


def _synthesise(win, text: str) -> None:
    dialog = win.synthesise()
    dialog.typed.setText(text)
    dialog.buttons.button(QtWidgets.QDialogButtonBox.StandardButton.Ok).click()
    assert not dialog.isVisible(), dialog.message.text()


def test_synthesised_phones_become_a_recording_with_model_curves(qtbot, tmp_path):
    win = make_window(qtbot)
    _synthesise(win, PHONES)
    doc = win.doc
    rec = doc.recording
    assert doc.current == 1 and len(doc.recordings) == 2
    assert [s.label for s in rec.phones] == [p.split(":")[0] for p in PHONES.split()]
    assert rec.phones[-1].end == pytest.approx(0.93)
    plot = win.plots.plots["LO"]
    y = np.asarray(plot.model.yData)
    assert np.isfinite(y).all() and y.min() < -3.0  # the lips close for b and m
    assert not np.isfinite(np.asarray(rec.channels["LO"])).any()  # no data
    status = win.statusBar().currentMessage()
    assert status.count("zz") == 1, status  # named once, though it occurs twice
    assert "recorded: none" in win.mouth.note.text()
    # tunable like any other: the target of its /m/ moves its curve
    before = y.min()
    T = doc.value("M", "LO", "T")
    doc.undo_stack.push(SetParam(doc, "M", "LO", "T", T, T - 5.0))
    assert np.asarray(plot.model.yData).min() < before - 2.0
    doc.undo_stack.undo()
    doc.undo_stack.undo()
    assert len(doc.recordings) == 1
    doc.undo_stack.redo()
    # saved and reopened
    path = tmp_path / "with_phones.json"
    assert win.files.save_to(path)
    recs, problems = Session.load(path).load_recordings()
    assert not problems
    assert [(s.label, s.start, s.end) for s in recs[1].phones] == [
        (s.label, s.start, s.end) for s in rec.phones]


def test_the_dialog_says_what_is_wrong_and_stays_open(qtbot):
    win = make_window(qtbot)
    dialog = win.synthesise()
    dialog.typed.setText("_:200 b:eighty")
    dialog.buttons.button(QtWidgets.QDialogButtonBox.StandardButton.Ok).click()
    assert dialog.isVisible()
    assert "b:eighty" in dialog.message.text()
    assert len(win.doc.recordings) == 1
    dialog.reject()


def test_export_animation_writes_what_synth_writes(qtbot, tmp_path):
    win = make_window(qtbot)
    _synthesise(win, PHONES)
    dialog = win.export_animation()
    dialog.format.setCurrentIndex(dialog.format.findData("fap"))
    dialog.fps.setValue(50.0)
    dialog.mns0.setValue(32.0)
    (tmp_path / "gui").mkdir()
    out = tmp_path / "gui" / "phones.fap"
    dialog.out.setText(str(out))
    dialog.buttons.button(QtWidgets.QDialogButtonBox.StandardButton.Ok).click()
    assert not dialog.isVisible(), dialog.message.text()
    preset = tmp_path / "preset.json"
    win.doc.preset.save(preset)
    (tmp_path / "cli").mkdir()
    ref = tmp_path / "cli" / "phones.fap"
    assert main(["synth", "--preset", str(preset), "--phones", PHONES, "--format", "fap",
                 "--fps", "50", "--mns0", "32", "--out", str(ref)]) == 0
    assert out.read_text() == ref.read_text()
    assert out.read_text().startswith("2.1 phones 50 ")
    # the warnings are shown: the unknown symbol at least
    box = win.messages.last
    assert box is not None and "ZZ" in box.text().upper()


def test_a_failed_export_names_the_problem_and_keeps_the_dialog(qtbot, tmp_path):
    win = make_window(qtbot)
    dialog = win.export_animation()
    dialog.format.setCurrentIndex(dialog.format.findData("livelink"))
    bad = tmp_path / "bad.json"
    bad.write_text("{}")
    dialog.mapping.setText(str(bad))
    dialog.out.setText(str(tmp_path / "x.csv"))
    dialog.buttons.button(QtWidgets.QDialogButtonBox.StandardButton.Ok).click()
    assert dialog.isVisible()
    assert "bad.json" in dialog.message.text()
    assert not (tmp_path / "x.csv").exists()
    dialog.reject()
    QtCore.QCoreApplication.processEvents()
