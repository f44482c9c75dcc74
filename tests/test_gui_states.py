"""What the window says about the state it is in, driven through its widgets on the bundled
recordings: a recording opened alone starts from the default preset; a recording that cannot
be fitted (no phones, no data) says so and Refine says why it is off; load warnings show in
the status line and the Recordings list; the Residuals window alone shows the whole
recording; edits made after a proposal arrived survive Accept; the panel says in words what
a refinement decided; the proposal's tables have room at 1600 x 1000."""

from __future__ import annotations

import dataclasses

import numpy as np
import pytest

pytest.importorskip("PySide6")
pytest.importorskip("pytestqt")

from PySide6 import QtCore, QtWidgets  # noqa: E402

from core import metrics, report  # noqa: E402
from core.loaders import load_recording  # noqa: E402
from core.preset import Preset  # noqa: E402
from core.session import Session, fit_and_validation  # noqa: E402
from tests.gui_support import click_recording, make_window, recording_cell, settle, shown_text  # noqa: E402
from tests.paths import DATA, DEMO_PRESET, EMU, HPRC, MOCHA, SESSIONS  # noqa: E402

pytestmark = pytest.mark.usefixtures("isolated_settings")


def _wait_status(qtbot, win, text: str) -> str:
    qtbot.waitUntil(lambda: text in win.status.currentMessage(), timeout=3000)
    return win.status.currentMessage()


def _type(qtbot, spin, text: str) -> None:
    spin.setFocus()
    spin.lineEdit().selectAll()
    qtbot.keyClicks(spin.lineEdit(), text)
    qtbot.keyClick(spin.lineEdit(), QtCore.Qt.Key.Key_Return)


# -- a recording opened alone -------------------------------------------------------------
def test_a_recording_opened_alone_starts_from_the_default_preset_and_says_so(qtbot):
    from gui.app import build_window

    win = build_window([HPRC], autosave=False)
    qtbot.addWidget(win)
    win.resize(1600, 1000)
    win.show()
    qtbot.waitExposed(win)
    settle()
    doc = win.doc
    assert [r.path.name for r in doc.recordings] == [HPRC.name]
    assert doc.preset.phonemes == Preset.load(DEMO_PRESET).phonemes
    status = _wait_status(qtbot, win, DEMO_PRESET.name)
    assert "default preset" in status
    # the model is not a straight line: the lips close for the sentence's /b/ and /p/
    rec = doc.recording
    model = np.asarray(win.plots.plots["LO"].model.yData, float)
    np.testing.assert_allclose(model, metrics.predicted_channel(doc.preset, rec, "LO"))
    assert np.nanmax(model) - np.nanmin(model) > 5.0
    # both steps undo: the recording, then the preset (the session as it was)
    doc.undo_stack.undo()
    doc.undo_stack.undo()
    assert not doc.recordings and not doc.preset.phonemes


def test_phones_synthesised_in_an_empty_window_start_from_the_default_preset(qtbot):
    win = make_window(qtbot, recordings=[])
    doc = win.doc
    assert not doc.preset.phonemes and not doc.recordings
    # cancelled: the session is as it was
    dialog = win.synthesise()
    dialog.buttons.button(QtWidgets.QDialogButtonBox.StandardButton.Cancel).click()
    assert not doc.preset.phonemes and doc.undo_stack.count() == 0
    # the dialog reads the phones with the preset they will be drawn with
    dialog = win.synthesise()
    assert dialog.preset.phonemes == Preset.load(DEMO_PRESET).phonemes
    dialog.reject()
    # accepted: the phones are drawn with the default preset's values, and the status says so
    dialog = win.synthesise()
    dialog.typed.setText("_:200 b:80 a:120 m:90 a:150 _:200")
    dialog.buttons.button(QtWidgets.QDialogButtonBox.StandardButton.Ok).click()
    assert not dialog.isVisible(), dialog.message.text()
    assert doc.preset.phonemes == Preset.load(DEMO_PRESET).phonemes
    assert "default preset" in _wait_status(qtbot, win, DEMO_PRESET.name)
    model = np.asarray(win.plots.plots["LO"].model.yData, float)
    np.testing.assert_allclose(model, metrics.predicted_channel(doc.preset, doc.recording, "LO"))
    assert np.nanmax(model) - np.nanmin(model) > 5.0  # the lips close for /b/ and /m/
    doc.undo_stack.undo()
    doc.undo_stack.undo()
    assert not doc.recordings and not doc.preset.phonemes


def test_a_file_that_does_not_open_leaves_a_new_session_as_it_was(qtbot, tmp_path):
    bad = tmp_path / "broken.mat"
    bad.write_bytes(b"not a MATLAB file")
    win = make_window(qtbot, recordings=[])
    assert win.files.add_recordings([bad]) == 0
    assert str(bad.name) in win.messages.last.informativeText()
    doc = win.doc
    assert not doc.preset.phonemes and not doc.session.recordings
    assert not doc.undo_stack.canUndo()


def test_a_session_with_values_keeps_them_when_a_recording_is_added(qtbot):
    win = make_window(qtbot)  # the HPRC demo session: its own values
    doc = win.doc
    before = doc.preset.to_json()
    steps = doc.undo_stack.count()
    assert win.files.add_recordings([MOCHA]) == 1
    assert doc.preset.to_json() == before and doc.undo_stack.count() == steps + 1


# -- recordings that cannot be fitted --------------------------------------------------
def test_a_synthesised_recording_has_no_role_in_fitting_and_says_so(qtbot):
    win = make_window(qtbot)
    doc, panel = win.doc, win.recordings
    dialog = win.synthesise()
    dialog.typed.setText("_:200 b:80 a:120 m:90 a:150 _:200")
    dialog.buttons.button(QtWidgets.QDialogButtonBox.StandardButton.Ok).click()
    assert not dialog.isVisible(), dialog.message.text()
    assert doc.current == 1 and doc.recording.phones
    tip = recording_cell(panel, 1, "name", QtCore.Qt.ItemDataRole.ToolTipRole)
    assert recording_cell(panel, 1, "role") == "none"
    assert "no recorded data" in tip
    assert "fitted by the refinement" not in tip
    assert not panel.role.isEnabled() and panel.role.currentText() == ""
    assert "no recorded data" in panel.role.toolTip()
    assert not panel.span.isEnabled() and "no data" in panel.span.text()
    # it is in neither part of a refinement; the HPRC sentence still is
    fit, val = fit_and_validation(doc.pairs)
    assert [n for n, _ in fit] == [doc.session.recordings[0].id] and not val
    assert win.refinement.refine_btn.isEnabled()
    # back on the real recording, its role is there again
    click_recording(qtbot, panel, 0)
    assert doc.current == 0 and panel.role.isEnabled() and panel.role.currentText() == "fit"


def test_refine_is_off_on_a_recording_without_phones_and_says_why(qtbot):
    ag = load_recording(DATA / "ag501" / "0021.pos")
    assert not ag.phones
    win = make_window(qtbot, recordings=[ag])
    ref = win.refinement
    assert not ref.refine_btn.isEnabled() and not ref.select_btn.isEnabled()
    assert ref.blocked.isVisible() and "phone labels" in ref.blocked.text()
    assert ref.refine_btn.toolTip() == ref.blocked.text()
    qtbot.keyClick(win, QtCore.Qt.Key.Key_R, QtCore.Qt.KeyboardModifier.ControlModifier)
    assert not ref.running() and win.doc.proposal is None
    # a labelled recording added: Refine is on, the reason goes
    assert win.files.add_recordings([HPRC]) == 1
    assert ref.refine_btn.isEnabled() and not ref.blocked.isVisible()
    assert ref.refine_btn.toolTip().startswith("run the guarded refinement")


def test_refine_is_off_on_synthesised_phones_alone(qtbot):
    win = make_window(qtbot, recordings=[])
    dialog = win.synthesise()
    dialog.typed.setText("_:200 b:80 a:120 _:200")
    dialog.buttons.button(QtWidgets.QDialogButtonBox.StandardButton.Ok).click()
    ref = win.refinement
    assert len(win.doc.recordings) == 1
    assert not ref.refine_btn.isEnabled() and "no data" in ref.blocked.text()


# -- load warnings ------------------------------------------------------------------------
def test_load_warnings_show_in_the_status_line_and_the_recordings_list(qtbot):
    """The EMU sentence: its last 40 frames are zero padding, and one phone is long enough
    to take in a pause the labels do not mark; the loader's two warnings."""
    win = make_window(qtbot, recordings=[])
    panel = win.recordings
    assert win.files.add_recordings([EMU]) == 1
    emu = win.doc.recording
    assert len(emu.warnings) == 2 and "zeros" in emu.warnings[0]
    status = _wait_status(qtbot, win, emu.warnings[0])
    assert f"{EMU.name}: \u26a0 {emu.warnings[0]} (+1 more" in status
    name, said = recording_cell(panel, 0, "name"), recording_cell(panel, 0, "warnings")
    assert name == EMU.name and said.startswith("\u26a0 ")
    assert said[2:30] == emu.warnings[0][:28] and said.endswith("(+1 more: hover)")
    tip = recording_cell(panel, 0, "name", QtCore.Qt.ItemDataRole.ToolTipRole)
    assert all(w in tip for w in emu.warnings)
    # a recording without warnings selected, then the EMU sentence again: they come back
    assert win.files.add_recordings([HPRC]) == 1
    assert recording_cell(panel, 1, "name") == HPRC.name  # nothing noticed there
    assert recording_cell(panel, 1, "warnings") == ""
    qtbot.waitUntil(lambda: emu.warnings[0] not in win.status.currentMessage(),
                    timeout=3000)
    click_recording(qtbot, panel, 0)
    assert win.doc.recording is emu
    _wait_status(qtbot, win, emu.warnings[0])
    # MOCHA's labels run past the end of its signal: one warning, on opening too
    assert win.files.add_recordings([MOCHA]) == 1
    mocha = win.doc.recording
    assert "runs past the end" in mocha.warnings[0]
    _wait_status(qtbot, win, mocha.warnings[0])


# -- the Residuals window -----------------------------------------------------------------
def test_the_residuals_window_alone_shows_the_whole_recording(qtbot):
    win = make_window(qtbot)
    ref, rec = win.refinement, win.doc.recording
    qtbot.mouseClick(ref.residuals_btn, QtCore.Qt.MouseButton.LeftButton)
    view = ref.view
    assert view.isVisible() and view.residuals.isVisible() and not view.compare.isVisible()
    settle()
    x0, x1 = view.residuals.getViewBox().viewRange()[0]
    assert x0 <= float(rec.t0) and x1 >= float(rec.end)
    assert x1 - x0 < 1.1 * (float(rec.end) - float(rec.t0))
    t = view.residual_curves["current"].xData
    assert t[0] == rec.times[0] and t[-1] == rec.times[-1]
    # Compare beside it: one time axis; a zoom in one follows in the other
    qtbot.mouseClick(ref.compare_btn, QtCore.Qt.MouseButton.LeftButton)
    settle()
    assert view.compare.getViewBox().viewRange()[0] == pytest.approx([x0, x1])
    view.residuals.setXRange(0.5, 1.0, padding=0)
    assert view.compare.getViewBox().viewRange()[0] == pytest.approx([0.5, 1.0])


# -- a proposal and what comes after it ---------------------------------------------------
def _window_on(qtbot, session_file: str, free: tuple[str, ...], **options):
    """A window on a bundled session's real recordings, LO alone fitted, ``free`` free on
    it, ``options`` over the session's settings: a refinement of seconds."""
    session = Session.load(SESSIONS / session_file)
    pairs, problems = session.load_all()
    assert not problems
    session.set_free(list(free), True, channels=["LO"])
    win = make_window(qtbot, recordings=[r for _, r in pairs], session=session)
    win.refinement.refine_options = lambda: dataclasses.replace(
        session.settings, channels=["LO"], **{"max_iter": 15, **options})
    return win


def _refine(qtbot, win):
    ref = win.refinement
    qtbot.mouseClick(ref.refine_btn, QtCore.Qt.MouseButton.LeftButton)
    assert ref.running()
    qtbot.waitUntil(lambda: ref.worker is None, timeout=300_000)
    res = win.doc.proposal
    assert res is not None and res.ok, ref.refine_status.text()
    return res


def _pooled_validation(preset, doc, channel="LO"):
    """The pooled validation RMSE of ``preset``, from the recordings and their roles."""
    parts = []
    for ref, rec in doc.pairs:
        if not rec.phones or channel not in rec.channels:
            continue
        if ref.role == "validate":
            parts.append(rec)
        elif ref.fit_span is not None:
            inside = (rec.times >= ref.fit_span[0]) & (rec.times < ref.fit_span[1])
            parts.append(rec.masked(~inside))
    return metrics.pooled_errors(
        metrics.recording_errors(preset, r, [channel])[channel] for r in parts).rmse_mm


def test_accept_keeps_an_edit_made_after_the_proposal_arrived(qtbot):
    """The demo session's three sentences, LO's targets free. After the proposal, B's target
    on LO is typed in the Parameters panel: the panel says the proposal is stale there, and
    Accept keeps the typed value and takes the proposal's everywhere else."""
    win = _window_on(qtbot, "demo.json", ("T",))
    doc, ref = win.doc, win.refinement
    seed, n_history = doc.preset.copy(), len(doc.history())
    res = _refine(qtbot, win)
    assert not ref.stale.isVisible()
    proposal = res.proposal
    moved = [ph for ph in proposal.phonemes
             if proposal.get(ph, "LO", "T") != seed.get(ph, "LO", "T")]
    assert "B" in moved and len(moved) > 2
    other = next(ph for ph in moved if ph != "B")
    doc.select("B", "LO")
    row = win.panel.rows["T"]
    # an edit undone before Accept is no edit
    _type(qtbot, row.spin, "0.95")
    assert ref.stale.isVisible() and "B/LO/T" in ref.stale.text()
    doc.undo_stack.undo()
    assert not ref.stale.isVisible()
    _type(qtbot, row.spin, "0.95")
    assert doc.value("B", "LO", "T") == pytest.approx(0.95)
    assert ref.stale.isVisible() and ref.stale.text().startswith("You changed B/LO/T since")
    assert "before your edits" in ref.proposal_caption.text()
    # the model variant chosen after the proposal too (the arrow keys on the closed box)
    assert res.seed.variant == "monotone"
    win.panel.variant.setFocus()
    qtbot.keyClick(win.panel.variant, QtCore.Qt.Key.Key_Down)
    assert doc.preset.variant == "printed"
    assert "B/LO/T, the model variant (printed)" in ref.stale.text()
    qtbot.mouseClick(ref.accept_btn, QtCore.Qt.MouseButton.LeftButton)
    # the edits stand; every other value the refinement moved is the proposal's
    assert doc.value("B", "LO", "T") == pytest.approx(0.95)
    assert doc.preset.variant == "printed"
    for ph in moved:
        if ph != "B":
            assert doc.value(ph, "LO", "T") == proposal.get(ph, "LO", "T")
    assert "Kept your values of B/LO/T" in ref.refine_status.text()
    assert doc.history()[-1].accepted and "B/LO/T" in doc.history()[-1].message
    assert not ref.stale.isVisible()
    rec = doc.recording
    model = np.asarray(win.plots.plots["LO"].model.yData)
    np.testing.assert_allclose(model, metrics.predicted_channel(doc.preset, rec, "LO"))
    assert not np.allclose(model, metrics.predicted_channel(proposal, rec, "LO"))
    # Undo: the values as they were just before Accept, the edits included
    doc.undo_stack.undo()
    assert doc.value("B", "LO", "T") == pytest.approx(0.95)
    assert doc.preset.variant == "printed"
    assert doc.value(other, "LO", "T") == seed.get(other, "LO", "T")
    assert len(doc.history()) == n_history


def test_the_panel_says_what_a_validated_refinement_decided(qtbot):
    """The demo session: the fit parts of HPRC and EMU, judged on their last thirds and on
    MOCHA. The panel says that the proposal was kept and what validation found, with the
    pooled validation RMSE before and after; Details opens on the same words."""
    win = _window_on(qtbot, "demo.json", ("T",))
    doc, ref = win.doc, win.refinement
    seed = doc.preset.copy()
    res = _refine(qtbot, win)
    assert "LO" not in res.kept_seed  # the guard let it through
    vb, va = _pooled_validation(seed, doc), _pooled_validation(res.proposal, doc)
    text = shown_text(ref.decision)
    assert ref.decision.isVisible() and text == "\n".join(report.decision_lines(res))
    verdict = ("as good" if f"{va:.2f}" == f"{vb:.2f}" else "better" if va < vb else "worse")
    assert text.startswith(f"LO: the proposal, {verdict} on the validation parts")
    assert f": validation RMSE {vb:.2f} \u2192 {va:.2f} mm (fit RMSE " in text
    qtbot.mouseClick(ref.details_btn, QtCore.Qt.MouseButton.LeftButton)
    body = ref.details.findChild(QtWidgets.QPlainTextEdit).toPlainText().splitlines()
    assert body[1] == f"decision: {text}"


def test_the_validation_guard_says_it_kept_the_seed_and_why(qtbot):
    """The HPRC sentence fitted on its first 35 % (set in the Recordings panel) with LO's
    targets, offsets and rates free and no pull to the seed: the fit learns that part and
    does worse on the rest. The guard keeps the seed, and the panel says so with the
    validation RMSE the proposal would have had."""
    win = _window_on(qtbot, "hprc.json", ("T", "dt", "q_bw", "q_fw"), max_iter=40,
                     reg_lambda=0.0, guard_validation=True)
    doc, ref = win.doc, win.refinement
    win.recordings.span.setValue(35)
    seed = doc.preset.copy()
    res = _refine(qtbot, win)
    vb = _pooled_validation(seed, doc)
    assert all(res.proposal.params(ph, "LO") == seed.params(ph, "LO")
               for ph in seed.phonemes)  # the seed's values on LO
    kb, ka = res.kept_seed["LO"]
    assert kb == pytest.approx(vb) and ka > kb
    assert shown_text(ref.decision) == (
        f"LO: kept the seed: the proposal raised the validation RMSE {vb:.2f} \u2192 "
        f"{ka:.2f} mm (the validation guard)")


def test_the_proposal_and_what_to_look_at_have_room_at_1600_by_1000(qtbot):
    """The demo session with LO's targets, rates and exponents free under a weak prior: a
    proposal of seven error rows and a dozen correlated pairs to look at. At 1600 x 1000
    the panel shows at least six rows of each."""
    win = _window_on(qtbot, "demo.json", ("T", "q_bw", "q_fw", "c_bw", "c_fw"),
                     max_iter=40, reg_lambda=100.0, guard_validation=False)
    ref = win.refinement
    win.resize(1600, 1000)
    settle()
    res = _refine(qtbot, win)
    settle()

    def rows_shown(table) -> int:
        view = table.viewport().rect()
        return sum(view.contains(table.visualItemRect(table.item(r, 0)))
                   for r in range(table.rowCount()))

    table = ref.proposal_table
    assert table.isVisible() and table.rowCount() == len(report.error_rows(res)) >= 6
    assert rows_shown(table) >= 6
    look = ref.warnings
    n = look.rowCount()
    assert n == len(report.warning_rows(res)) > 6
    assert ref.tabs.tabText(1) == f"Look at ({n})"
    ref.tabs.setCurrentIndex(1)
    settle()
    assert look.isVisible() and rows_shown(look) >= 6
    # the settings fold while a proposal is shown; a click brings them back, and they are
    # there again once the proposal is decided
    assert not ref.settings.isVisible()
    qtbot.mouseClick(ref.settings_btn, QtCore.Qt.MouseButton.LeftButton)
    assert ref.settings.isVisible()
    qtbot.mouseClick(ref.settings_btn, QtCore.Qt.MouseButton.LeftButton)
    qtbot.mouseClick(ref.reject_btn, QtCore.Qt.MouseButton.LeftButton)
    assert ref.settings.isVisible() and ref.tabs.currentIndex() == 2
