"""The tokens view on the demo session: typed phonemes, drawn tokens, a target dragged."""

from __future__ import annotations

import numpy as np
import pytest
from PySide6 import QtCore

from tests.gui_support import make_window, mouse_drag, settle, shown_text, view_to_widget

pytestmark = pytest.mark.usefixtures("isolated_settings")


@pytest.fixture(scope="module")
def demo_pairs():
    from core.session import Session
    from tests.paths import SESSIONS

    session = Session.load(SESSIONS / "demo.json")
    pairs, problems = session.load_all()
    assert not problems, problems
    return pairs


@pytest.fixture
def view(qtbot, demo_pairs):
    """A shown tokens view over a fresh copy of the demo session."""
    from core.session import Session
    from gui.document import Document
    from gui.tokens_view import TokensView
    from tests.paths import SESSIONS

    session = Session.load(SESSIONS / "demo.json")
    doc = Document(session, [(ref, rec) for ref, (_, rec) in zip(session.recordings,
                                                                 demo_pairs, strict=True)])
    v = TokensView(doc)
    qtbot.addWidget(v)
    v.resize(900, 900)
    v.show()
    qtbot.waitExposed(v)
    return v


def _type_query(qtbot, view, text: str) -> None:
    edit = view.query.lineEdit()
    edit.selectAll()
    qtbot.keyClicks(edit, text)
    qtbot.keyClick(edit, QtCore.Qt.Key.Key_Return)
    settle()


def _curves(item) -> list[np.ndarray]:
    """The separate curves of one NaN-joined item, as drawn."""
    x, y = item.getData()
    if x is None:
        return []
    cuts = np.flatnonzero(np.isnan(x))
    return [c for c in np.split(y, cuts) if np.isfinite(c).any()]


def _core_curves(view, channel: str):
    from core.tokens import TokenSet, find_tokens

    doc = view.doc
    pairs = [(ref.id, rec) for ref, rec in doc.pairs]
    ts = TokenSet(find_tokens(doc.preset, pairs, view.query.currentText()),
                  [r for _, r in pairs], align=view.align.currentData(),
                  before=view.before.value() / 1000, after=view.after.value() / 1000,
                  from_rest=True)
    return ts.curves(doc.preset, channel)


def test_typed_phoneme_draws_every_token_and_the_mean(qtbot, view):
    assert view.query.findText("B") >= 0  # the session's phonemes are offered
    _type_query(qtbot, view, "AH")
    want = _core_curves(view, "LO")
    assert len(want.data) == 11
    ct = view.plots["LO"]
    assert len(_curves(ct.data.tokens)) == 11 and len(_curves(ct.model.tokens)) == 11
    x, y = ct.data.mean.getData()
    assert np.allclose(x, want.times) and np.allclose(y, want.data_band.mean)
    _, ym = ct.model.mean.getData()
    assert np.allclose(ym, want.model_band.mean)
    assert "11 tokens of AH in 3 recordings" in shown_text(view.status)
    assert set(view.plots) == {"LO", "ULO", "LLO", "ULP", "LLP", "LW", "JO"}


def test_bands_and_tokens_can_be_hidden(qtbot, view):
    _type_query(qtbot, view, "N")
    ct = view.plots["JO"]
    assert ct.data.band.isVisible() and ct.model.tokens.isVisible()
    qtbot.mouseClick(view.show_bands, QtCore.Qt.MouseButton.LeftButton)
    assert not ct.data.band.isVisible() and not ct.model.mean.isVisible()
    assert ct.data.tokens.isVisible()
    qtbot.mouseClick(view.show_tokens, QtCore.Qt.MouseButton.LeftButton)
    assert not ct.data.tokens.isVisible() and not ct.model.tokens.isVisible()


def test_an_unknown_phoneme_is_reported_and_the_tokens_stay(qtbot, view):
    _type_query(qtbot, view, "B")
    shown = view.tokens
    _type_query(qtbot, view, "AA QQ")
    assert "'QQ'" in shown_text(view.status) and "phonemes are" in shown_text(view.status)
    assert view.tokens is shown and len(_curves(view.plots["LO"].data.tokens)) == 2


def test_start_alignment_changes_the_axis(qtbot, view):
    _type_query(qtbot, view, "B")
    centre = view.plots["LO"].data.mean.getData()[1].copy()
    view.align.setCurrentIndex(view.align.findData("start"))
    settle()
    want = _core_curves(view, "LO")
    got = view.plots["LO"].data.mean.getData()[1]
    assert np.allclose(got, want.data_band.mean) and not np.allclose(got, centre)


def test_dragging_the_target_moves_every_model_curve_and_undoes(qtbot, view):
    _type_query(qtbot, view, "B")
    doc, ct = view.doc, view.plots["LO"]
    T0 = doc.value("B", "LO", "T")
    before = [c.copy() for c in _curves(ct.model.tokens)]
    data = [c.copy() for c in _curves(ct.data.tokens)]
    assert ct.target.value() == pytest.approx(T0)
    start = view_to_widget(view.graphics, ct.plot, 0.1, T0)
    end = view_to_widget(view.graphics, ct.plot, 0.1, T0 + 5.0)
    seen = []

    def during(_k: int) -> None:  # what is drawn mid-drag is the model of the moved target
        seen.append(doc.value("B", "LO", "T"))
        mean = _core_curves(view, "LO").model_band.mean
        assert np.allclose(ct.model.mean.getData()[1], mean, atol=1e-9)

    mouse_drag(view.graphics.viewport(), start, end, steps=6, between=during)
    T1 = doc.value("B", "LO", "T")
    assert T1 == pytest.approx(T0 + 5.0, abs=0.3)
    assert len(set(seen)) > 3  # the target followed during the drag
    assert doc.undo_stack.count() == 1  # one undo step for the drag
    after = _curves(ct.model.tokens)
    for b, a in zip(before, after, strict=True):
        assert np.nanmax(a - b) > 1.0  # every token's model moved towards the new target
    assert all(np.array_equal(d, n, equal_nan=True)
               for d, n in zip(data, _curves(ct.data.tokens), strict=True))
    want = _core_curves(view, "LO")
    assert np.allclose(ct.model.mean.getData()[1], want.model_band.mean)
    assert ct.target.value() == pytest.approx(T1)
    doc.undo_stack.undo()
    settle()
    assert doc.value("B", "LO", "T") == T0
    assert ct.target.value() == pytest.approx(T0)
    for b, a in zip(before, _curves(ct.model.tokens), strict=True):
        assert np.allclose(a, b, equal_nan=True)


def test_another_current_recording_keeps_the_tokens_and_a_removed_one_drops_them(qtbot, view):
    _type_query(qtbot, view, "B")
    shown = view.tokens
    view.doc.set_current(1)
    settle()
    assert view.tokens is shown  # the same tokens: nothing found again
    view.doc.remove_recording(0)  # the HPRC sentence and its B go
    settle()
    assert len(view.tokens) == 1 and view.tokens.tokens[0].central.label == "b"
    assert len(_curves(view.plots["LO"].data.tokens)) == 1
    _type_query(qtbot, view, "DH")  # only the HPRC sentence and MOCHA's have it
    view.doc.remove_recording(1)  # MOCHA's: now no recording has DH
    settle()
    assert view.tokens is None and "'DH'" in shown_text(view.status)
    assert _curves(view.plots["LO"].data.tokens) == []
    assert not view.plots["LO"].target.isVisible()
    T = view.doc.value("DH", "LO", "T")
    view.plots["LO"].target.setValue(T + 3)  # nothing to drag: the preset stays
    assert view.doc.value("DH", "LO", "T") == T and view.doc.undo_stack.count() == 0


def test_the_window_opens_the_view_on_the_selected_phoneme(qtbot):
    win = make_window(qtbot)
    win.doc.select("B", "LO")
    win.action_set["compare_tokens"].trigger()
    settle()
    view = win.tokens_view
    assert view.isVisible() and view.query.currentText() == "B"
    assert len(view.tokens) == 1  # the HPRC sentence's one B
    assert len(_curves(view.plots["LO"].data.tokens)) == 1


def test_export_measurements_writes_what_the_command_writes(qtbot, view, tmp_path,
                                                             monkeypatch):
    from PySide6 import QtWidgets

    from cli.main import main
    from tests.paths import SESSIONS

    _type_query(qtbot, view, "b")  # read as B, as the command's --phones B is
    ours = tmp_path / "window.csv"
    monkeypatch.setattr(QtWidgets.QFileDialog, "getSaveFileName",
                        lambda *a, **k: (str(ours), "CSV (*.csv)"))
    qtbot.mouseClick(view.export_button, QtCore.Qt.MouseButton.LeftButton)
    assert "Wrote 28 rows" in shown_text(view.status)
    theirs = tmp_path / "cli.csv"
    assert main(["measure", str(SESSIONS / "demo.json"), "--phones", "B", "--out",
                 str(theirs)]) == 0
    assert ours.read_bytes() == theirs.read_bytes()
    assert not view.export_measurements(str(tmp_path))  # a folder: refused, said, kept
    assert "not written" in shown_text(view.status) and "is a folder" in shown_text(view.status)
    assert len(view.tokens) == 2


def test_landmark_alignment_puts_each_tokens_landmark_at_zero(qtbot, view):
    _type_query(qtbot, view, "AH")
    view.align.setCurrentIndex(view.align.findData("max_constriction"))
    settle()
    want = _core_curves(view, "LO")
    x, y = view.plots["LO"].data.mean.getData()
    assert np.allclose(y, want.data_band.mean, equal_nan=True)
    assert "max. constriction" in view.plots["JO"].plot.getAxis("bottom").labelText
    found = int(np.isfinite(view.tokens.anchors("LO")).sum())
    assert 0 < found < len(view.tokens)  # not every AH has a gesture in LO's data
    assert len(_curves(view.plots["LO"].data.tokens)) == found
    assert f"max. constriction found: LO {found}" in shown_text(view.status)


def test_the_phoneme_box_offers_its_tokens(qtbot):
    from PySide6 import QtWidgets

    win = make_window(qtbot)
    box = win.panel.phoneme

    def right_click_and_take_first() -> list[str]:
        box.customContextMenuRequested.emit(QtCore.QPoint(5, 5))
        menu = QtWidgets.QApplication.activePopupWidget()
        assert isinstance(menu, QtWidgets.QMenu)
        offered = [a.text() for a in menu.actions()]
        menu.actions()[0].trigger()
        menu.close()
        settle()
        return offered

    win.doc.select("P", "LO")
    assert right_click_and_take_first() == ["Compare Tokens of P\u2026"]
    assert win.tokens_view.query.currentText() == "P" and len(win.tokens_view.tokens) == 1
    win.doc.select("M", "LO")
    right_click_and_take_first()
    assert win.tokens_view.query.currentText() == "M"  # the same view, on the new phoneme


def test_a_target_drag_draws_cheaply_then_exactly_on_release(qtbot, view):
    from PySide6 import QtWidgets

    _type_query(qtbot, view, "B")
    doc, ct = view.doc, view.plots["LO"]
    T0 = doc.value("B", "LO", "T")
    # a step repaints the one rectangle around what moved, not a many-piece clip of it
    assert view.graphics.viewportUpdateMode() == \
        QtWidgets.QGraphicsView.ViewportUpdateMode.BoundingRectViewportUpdate
    assert ct.model.tokens.curve.opts["antialias"]
    start = view_to_widget(view.graphics, ct.plot, 0.1, T0)
    end = view_to_widget(view.graphics, ct.plot, 0.1, T0 + 4.0)
    seen = []

    def during(_k: int) -> None:  # mid-drag: no antialiasing, every token the model's
        if view._drag_old is None:
            return  # the drag has not started yet (pyqtgraph starts it past a few px)
        seen.append(doc.value("B", "LO", "T"))
        assert not ct.model.tokens.curve.opts["antialias"]
        want = _core_curves(view, "LO").model
        drawn = _curves(ct.model.tokens)
        assert len(drawn) == len(want) >= 2
        for d, w in zip(drawn, want, strict=True):
            assert np.allclose(d[np.isfinite(d)], w[np.isfinite(w)], atol=1e-9, rtol=0)

    mouse_drag(view.graphics.viewport(), start, end, steps=6, between=during)
    assert len(set(seen)) > 3 and doc.undo_stack.count() == 1
    # released: antialiased again, the model evaluated afresh (not the drag's linear step)
    assert ct.model.tokens.curve.opts["antialias"]
    want = _core_curves(view, "LO")
    for d, w in zip(_curves(ct.model.tokens), want.model, strict=True):
        assert np.array_equal(d[np.isfinite(d)], w[np.isfinite(w)])
    assert np.array_equal(ct.model.mean.getData()[1], want.model_band.mean, equal_nan=True)
