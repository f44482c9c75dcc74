"""The Refinement panel and the recordings' roles, driven through their widgets on the real
HPRC recording: a role and a fit span set in the Recordings panel, settings set in the
Refinement panel, one refinement whose fit and validation rows are core's report, the
warnings table, the residual and comparison plots, Accept and Undo."""

from __future__ import annotations

import math

import numpy as np
import pytest

pytest.importorskip("PySide6")
pytest.importorskip("pytestqt")

from PySide6 import QtCore, QtGui  # noqa: E402

from core import metrics, report  # noqa: E402
from core.session import HELD_OUT, VALIDATE, Session  # noqa: E402
from tests.gui_support import make_window, recording_cell, shown_text  # noqa: E402

pytestmark = pytest.mark.usefixtures("isolated_settings")

#: only LO's targets of these phonemes are free: a small problem
FREE = ("AH", "ER", "UW", "S", "IH", "B", "K")


def _free_lo_targets(session: Session) -> None:
    from core.params import PARAM_SPECS
    from core.session import ParamBound

    session.set_free(list(PARAM_SPECS), False)
    for ph in FREE:
        b = session.bound(ph, "LO", "T")
        session.set_bound(ph, "LO", "T", ParamBound(b.lower, b.upper, True, b.trust))
    # one target boxed in tightly around its seed: the fit ends at a bound (a warning)
    t = session.preset.get("AH", "LO", "T")
    session.set_bound("AH", "LO", "T", ParamBound(t - 0.01, t + 0.01, True, None))


def _click_row(qtbot, table, row: int) -> None:
    rect = table.visualItemRect(table.item(row, 0))
    qtbot.mouseClick(table.viewport(), QtCore.Qt.MouseButton.LeftButton,
                     pos=rect.center())


def _num(v):
    return "\u2013" if v is None or not math.isfinite(v) else f"{v:.2f}"


def test_role_set_through_the_widget_is_undoable_and_saved(qtbot, tmp_path):
    win = make_window(qtbot)
    doc, panel = win.doc, win.recordings
    ref0 = doc.session.recordings[0]
    assert ref0.role == "fit" and panel.role.currentText() == "fit"
    assert win.refinement.select_btn.isEnabled()  # a fit recording to cross-validate on
    panel.role.setFocus()
    qtbot.keyClick(panel.role, QtCore.Qt.Key.Key_Down)  # fit -> validate, as a user does
    assert doc.session.recordings[0].role == VALIDATE
    assert not win.refinement.select_btn.isEnabled()  # nothing to fit
    assert doc.pairs[0][0] is doc.session.recordings[0]
    assert recording_cell(panel, 0, "role") == "validate"
    assert not panel.span.isEnabled() and panel.span.text() == "all of it validates"
    doc.undo_stack.undo()
    assert doc.session.recordings[0] == ref0 and ref0.role == "fit"
    assert panel.role.currentText() == "fit" and panel.span.isEnabled()
    # a fit span: the first half fits, the rest validates
    rec = doc.recording
    panel.span.setValue(50)
    span = doc.session.recordings[0].fit_span
    t0, t1 = float(rec.times[0]), float(rec.times[-1])
    assert span == pytest.approx((t0, t0 + (t1 - t0) / 2))
    assert win.refinement.select_btn.isEnabled()
    # the Error dock: the fit part and the held-out part, side by side
    fit_e, val_e = win.errors.parts.figures("LO")
    lo = rec.channels["LO"]
    inside = (rec.times >= span[0]) & (rec.times < span[1])
    expect_fit = metrics.recording_errors(doc.preset, rec.masked(inside), ["LO"])["LO"]
    expect_val = metrics.recording_errors(doc.preset, rec.masked(~inside), ["LO"])["LO"]
    assert fit_e.rmse_mm == pytest.approx(expect_fit.rmse_mm)
    assert val_e.rmse_mm == pytest.approx(expect_val.rmse_mm)
    assert fit_e.n + val_e.n == int(np.isfinite(lo).sum())
    t = win.errors.parts
    want = ["LO", f"{expect_fit.rmse_mm:.2f}", f"{expect_val.rmse_mm:.2f}"]
    qtbot.waitUntil(lambda: [t.item(0, c).text() for c in range(3)] == want, timeout=2000)
    path = tmp_path / "s.json"
    doc.session.save(path)
    assert Session.load(path).recordings[0].fit_span == pytest.approx(span)
    doc.undo_stack.undo()
    assert doc.session.recordings[0].fit_span is None and panel.span.value() == 100


def test_refine_from_the_panel_with_a_fit_span_accept_and_undo(qtbot, tmp_path):
    win = make_window(qtbot)
    doc, ref_panel = win.doc, win.refinement
    _free_lo_targets(doc.session)
    win.recordings.span.setValue(60)
    # the settings, through the panel's widgets: undoable and saved with the session
    s = ref_panel.settings
    s.max_iter.setValue(15)
    s.reg_lambda.setValue(0.5)
    assert doc.session.settings.max_iter == 15 and doc.session.settings.reg_lambda == 0.5
    doc.undo_stack.undo()
    assert doc.session.settings.reg_lambda == 0.0 and s.reg_lambda.value() == 0.0
    # the prior, the noise and the tokens are typed, as a user does
    tokens0 = doc.session.settings.min_tokens
    for box, text in ((s.reg_lambda, "20000"), (s.noise, "0.5"), (s.min_tokens, "3")):
        box.lineEdit().selectAll()
        qtbot.keyClicks(box.lineEdit(), text)
        qtbot.keyClick(box.lineEdit(), QtCore.Qt.Key.Key_Return)
    st = doc.session.settings
    assert (st.reg_lambda, st.noise_mm, st.min_tokens) == (20000.0, 0.5, 3)
    s.noise.setValue(0.0)  # down to "estimated"
    assert doc.session.settings.noise_mm is None and s.noise.text() == "estimated"
    for _ in range(4):
        doc.undo_stack.undo()
    assert doc.session.settings.reg_lambda == 0.0 and s.reg_lambda.value() == 0.0
    assert doc.session.settings.min_tokens == tokens0 == s.min_tokens.value()
    s.channels["LLO"].setChecked(True)
    assert doc.session.fit_channels == ["LO", "LLO"]
    s.channels["LLO"].setChecked(False)
    assert doc.session.fit_channels == ["LO"]
    path = tmp_path / "s.json"
    doc.session.save(path)
    assert Session.load(path).settings.max_iter == 15
    seed = doc.preset.copy()
    qtbot.mouseClick(ref_panel.refine_btn, QtCore.Qt.MouseButton.LeftButton)
    assert ref_panel.running() and not s.isEnabled()
    qtbot.waitUntil(lambda: ref_panel.worker is None, timeout=180_000)
    res = doc.proposal
    assert res is not None and res.ok, ref_panel.refine_status.text()
    assert res.options.max_iter == 15
    # the proposal table is core's report, fit rows and validation rows
    rows = report.error_rows(res)
    t = ref_panel.proposal_table
    assert t.rowCount() == len(rows)
    assert {r.part for r in rows} == {"fit", "validation"}
    for k, row in enumerate(rows):
        cells = [t.item(k, c).text() for c in range(t.columnCount())]
        a = row.after
        assert cells == [row.channel, row.recording, _num(row.before.rmse_mm),
                         _num(a.rmse_mm), _num(a.mae_mm), _num(a.corr),
                         _num(a.baseline_rmse_mm), _num(a.adapted.rmse_mm), row.part]
        red = t.item(k, 3).foreground().color() == QtGui.QColor(170, 0, 0)
        assert red == row.worse  # validation rows: the whole row is red
    val = [r for r in rows if r.part == "validation"]
    assert val and val[0].recording == HELD_OUT.format(doc.session.recordings[0].id)
    # each fitted channel said once, in words; a channel that overfits in red
    decision = ref_panel.decision
    assert shown_text(decision) == "\n".join(report.decision_lines(res))
    for line in report.decision_lines(res):
        red = f'<span style="color:#aa0000">{line}</span>' in decision.text()
        assert red == (line.split(":", 1)[0] in report.overfitting(res)), line
    # residuals and the comparison, on demand
    qtbot.mouseClick(ref_panel.compare_btn, QtCore.Qt.MouseButton.LeftButton)
    qtbot.mouseClick(ref_panel.residuals_btn, QtCore.Qt.MouseButton.LeftButton)
    view = ref_panel.view
    assert view.isVisible() and view.compare.isVisible() and view.residuals.isVisible()
    rec = doc.recording
    doc.select(channel="LO")
    model = metrics.predicted_channel(res.proposal, rec, "LO")
    np.testing.assert_allclose(view.curves["proposal"].yData, model)
    np.testing.assert_allclose(view.curves["current"].yData,
                               metrics.predicted_channel(seed, rec, "LO"))
    np.testing.assert_allclose(view.residual_curves["proposal"].yData,
                               rec.channels["LO"] - model)
    assert view.curves["previous accepted"].yData is None or not len(
        view.curves["previous accepted"].yData)  # nothing accepted yet
    # the warnings table is the report's (a channel the guard took back lists nothing)
    w = report.warning_rows(res)
    assert ref_panel.warnings.rowCount() == len(w)
    assert not [x for x in w if f"/{x.parameter}/".split("/")[2] in res.kept_seed]
    # Accept: the session's values are the proposal, the entry is accepted; Undo restores
    n_hist = len(doc.history())
    qtbot.mouseClick(ref_panel.accept_btn, QtCore.Qt.MouseButton.LeftButton)
    assert doc.session.preset.to_json() == res.proposal.to_json()
    assert len(doc.history()) == n_hist + 1 and doc.history()[-1].accepted is True
    np.testing.assert_allclose(view.curves["previous accepted"].yData,
                               metrics.predicted_channel(seed, rec, "LO"))
    doc.undo_stack.undo()
    assert doc.session.preset.to_json() == seed.to_json()
    assert len(doc.history()) == n_hist
    doc.undo_stack.redo()
    assert doc.session.preset.to_json() == res.proposal.to_json()
    assert doc.history()[-1].accepted is True
    view.close()
    # fitted on all of it (nothing to guard): AH's target ends on its tight bound; a click
    # on a warning's row selects its phoneme and channel
    win.recordings.span.setValue(100)
    qtbot.mouseClick(ref_panel.refine_btn, QtCore.Qt.MouseButton.LeftButton)
    qtbot.waitUntil(lambda: ref_panel.worker is None, timeout=180_000)
    w = report.warning_rows(doc.proposal)
    assert ref_panel.warnings.rowCount() == len(w) > 0
    assert any(x.parameter == "AH/LO/T" and "bound" in x.what for x in w)
    k = next(i for i, x in enumerate(w) if not x.parameter.startswith(doc.phoneme + "/"))
    _click_row(qtbot, ref_panel.warnings, k)
    phoneme, channel, _ = w[k].parameter.rsplit("/", 2)
    assert (doc.phoneme, doc.channel) == (phoneme, channel)


def test_cross_validate_on_the_demo_says_two_sentences_are_too_few(qtbot):
    """The demo session's real recordings: two fit sentences (HPRC and EMU) are too few for
    cross-validation to choose from. The panel says so, the proposal is the seed, and the
    validation part (MOCHA) still judges it."""
    from core.options import RefineOptions
    from core.selection import MIN_GROUPS
    from tests.paths import SESSIONS

    session = Session.load(SESSIONS / "demo.json")
    pairs, problems = session.load_all()
    assert not problems
    win = make_window(qtbot, recordings=[r for _, r in pairs], session=session)
    ref_panel = win.refinement
    ref_panel.refine_options = lambda: RefineOptions(channels=["LO"], max_iter=15)
    assert ref_panel.select_btn.isEnabled()
    qtbot.mouseClick(ref_panel.select_btn, QtCore.Qt.MouseButton.LeftButton)
    qtbot.waitUntil(lambda: ref_panel.worker is None, timeout=180_000)
    res = win.doc.proposal
    assert res is not None and res.ok and res.selection["method"] == "none"
    text = shown_text(ref_panel.decision)
    assert text.startswith("LO: 2 fit utterances: too few to choose settings by "
                           f"cross-validation (it needs at least {MIN_GROUPS})")
    assert res.proposal.phonemes == session.preset.phonemes
    assert "tokens:" in ref_panel.decision.toolTip()
    assert any("fsew0" in name for name in res.validation_after)


def test_cross_validate_from_the_panel_says_what_it_kept_and_on_what_evidence(
        qtbot, tmp_path):
    """SYNTHETIC (cross-validation needs five utterances; the bundle has three): six
    utterances of a known truth. Cross-validate holds each out in turn, keeps the better
    candidate, refits on all, and the panel says in words what it kept, the error to expect
    on new speech with its spread, the noise, the prior and the tokens."""
    from core.options import RefineOptions
    from core.selection import TARGETS, Candidate
    from tests.gui_support import synthetic_corpus_window

    win, _ = synthetic_corpus_window(qtbot, tmp_path)
    ref_panel = win.refinement
    ref_panel.refine_options = lambda: RefineOptions(channels=["LO"], max_iter=15)
    ref_panel.selection_grid = [Candidate(1e4, "phoneme", TARGETS),
                                Candidate(1e2, "phoneme", TARGETS)]
    qtbot.mouseClick(ref_panel.select_btn, QtCore.Qt.MouseButton.LeftButton)
    assert ref_panel.running()
    qtbot.waitUntil(lambda: ref_panel.worker is None, timeout=180_000)
    res = win.doc.proposal
    assert res is not None and res.ok, ref_panel.refine_status.text()
    sel = res.selection
    assert sel["method"] == "cross-validation" and sel["folds"] == 5 and sel["n_groups"] == 6
    assert [c["label"] for c in sel["candidates"]] == [c.label for c in ref_panel.selection_grid]
    st = res.statistics["LO"]
    text = shown_text(ref_panel.decision)
    assert ref_panel.decision.isVisible() and text == "\n".join(report.decision_lines(res))
    assert sel["chosen"]["LO"] != "seed"  # the seed is 2-3 mm off the truth: it learns
    assert text.startswith(f"LO: kept {sel['chosen']['LO']}; {st['cv_rmse_mm']:.2f} ± "
                           f"{st['cv_sd_mm']:.2f} mm expected on new speech (seed "
                           f"{sel['seed_cv_rmse_mm']['LO']:.2f})")
    assert "5-fold cross-validation over 6 utterances" in text
    tip = ref_panel.decision.toolTip()
    assert f"noise {st['noise_mm']:.2f} mm (estimated)" in tip and "tokens:" in tip
    rows = report.error_rows(res)
    t = ref_panel.proposal_table
    assert [t.item(k, 3).text() for k in range(t.rowCount())] == [
        _num(r.after.rmse_mm) for r in rows]
    # Accept: the session's values are the refit's
    qtbot.mouseClick(ref_panel.accept_btn, QtCore.Qt.MouseButton.LeftButton)
    assert win.doc.session.preset.to_json() == res.proposal.to_json()


def test_tie_and_its_level_are_chosen_in_the_panel_and_undone(qtbot):
    win = make_window(qtbot)
    doc, s = win.doc, win.refinement.settings

    def choose(combo, text):
        combo.setFocus()
        while combo.currentText() != text:  # the arrow keys, as on a closed combo box
            qtbot.keyClick(combo, QtCore.Qt.Key.Key_Down)

    assert doc.session.settings.tie == "phoneme" and not s.tie_level.isEnabled()
    choose(s.tie, "shift")
    assert doc.session.settings.tie == "shift" and s.tie_level.isEnabled()
    choose(s.tie_level, "broad")
    assert doc.session.settings.tie_level == "broad"
    doc.undo_stack.undo()  # each choice the keys went through is a step (narrow, place, broad)
    assert doc.session.settings.tie_level == "place" and s.tie_level.currentText() == "place"
    while doc.undo_stack.canUndo():
        doc.undo_stack.undo()
    assert doc.session.settings.tie == "phoneme" and s.tie.currentText() == "phoneme"
    assert doc.session.settings.tie_level == "narrow" and not s.tie_level.isEnabled()


def test_speech_rate_typed_in_the_recordings_panel_is_undoable(qtbot):
    """A rate typed for the HPRC sentence goes into its session entry and into the rate the
    model takes (with T_rate the curve moves); Undo gives the labels' rate back."""
    win = make_window(qtbot)
    doc, panel = win.doc, win.recordings
    rec = doc.recording
    labels_rate = metrics.recording_rate(rec, doc.preset)
    assert labels_rate is not None
    assert panel.rate.text() == ""
    assert panel.rate.placeholderText().startswith(f"{labels_rate:.2f}")
    preset = doc.preset.copy()
    preset.rate_ref = labels_rate
    preset.set("AH", "LO", "T_rate", 2.0)
    before = metrics.predicted_channel(preset, doc.recording, "LO")

    panel.rate.setFocus()
    qtbot.keyClicks(panel.rate, "x-")  # the validator refuses what is not a rate
    assert panel.rate.text() == ""
    qtbot.keyClicks(panel.rate, "17.5")
    qtbot.keyClick(panel.rate, QtCore.Qt.Key.Key_Return)
    assert doc.session.recordings[0].rate_override == 17.5
    assert doc.pairs[0][0] is doc.session.recordings[0]
    assert metrics.recording_rate(doc.recording, doc.preset) == 17.5
    assert doc.undo_stack.undoText().startswith("speech rate of")
    after = metrics.predicted_channel(preset, doc.recording, "LO")
    assert np.nanmax(np.abs(after - before)) > 0.5  # the /ʌ/ targets followed the rate

    doc.undo_stack.undo()
    assert doc.session.recordings[0].rate_override is None
    assert metrics.recording_rate(doc.recording, doc.preset) == pytest.approx(labels_rate)
    assert panel.rate.text() == ""
    np.testing.assert_array_equal(metrics.predicted_channel(preset, doc.recording, "LO"),
                                  before)
    doc.undo_stack.redo()
    assert panel.rate.text() == "17.5"
    # emptying the field returns to the labels' rate, as one more undoable step
    panel.rate.setFocus()
    panel.rate.selectAll()
    qtbot.keyClick(panel.rate, QtCore.Qt.Key.Key_Delete)
    qtbot.keyClick(panel.rate, QtCore.Qt.Key.Key_Return)
    assert doc.session.recordings[0].rate_override is None
    doc.undo_stack.undo()
    assert doc.session.recordings[0].rate_override == 17.5


def test_a_role_or_a_rate_redraws_the_curves_and_keeps_the_plots_and_the_zoom(qtbot):
    win = make_window(qtbot)
    doc, panel, plots = win.doc, win.recordings, win.plots
    doc.preset.rate_ref = metrics.recording_rate(doc.recording, doc.preset)
    doc.preset.set("AH", "LO", "T_rate", 2.0)  # the /ʌ/ targets follow the rate
    vb = plots.plots["LO"].plot.getViewBox()
    vb.zoom_time(0.5, 1.5)
    built = dict(plots.plots)
    panel.role.setFocus()
    qtbot.keyClick(panel.role, QtCore.Qt.Key.Key_Down)  # fit -> validate
    assert doc.session.recordings[0].role == VALIDATE
    panel.rate.setFocus()
    qtbot.keyClicks(panel.rate, "17.5")
    qtbot.keyClick(panel.rate, QtCore.Qt.Key.Key_Return)
    assert metrics.recording_rate(doc.recording, doc.preset) == 17.5
    # the same plots, the same zoom; the model curve is the one at the new rate
    assert plots.plots == built
    assert vb.viewRange()[0] == pytest.approx([0.5, 1.5])
    cp = plots.plots["LO"]
    want = metrics.predicted_channel(doc.preset, doc.recording, "LO")
    np.testing.assert_allclose(cp.model.yData, want)
    doc.undo_stack.undo()  # back to the labels' rate: the curve follows
    np.testing.assert_allclose(cp.model.yData,
                               metrics.predicted_channel(doc.preset, doc.recording, "LO"))
    assert np.nanmax(np.abs(cp.model.yData - want)) > 0.5


def test_a_new_speech_rate_computes_the_fit_and_validation_figures_once(qtbot, monkeypatch):
    win = make_window(qtbot)
    doc, panel, parts = win.doc, win.recordings, win.errors.parts
    calls: list[str] = []
    figures = parts.figures
    monkeypatch.setattr(parts, "figures", lambda ch: calls.append(ch) or figures(ch))
    panel.rate.setFocus()
    qtbot.keyClicks(panel.rate, "17.5")
    qtbot.keyClick(panel.rate, QtCore.Qt.Key.Key_Return)
    rec = doc.recording
    want = f"{metrics.recording_errors(doc.preset, rec, ['LO'])['LO'].rmse_mm:.2f}"
    row = next(r for r in range(parts.rowCount()) if parts.item(r, 0).text() == "LO")
    qtbot.waitUntil(lambda: parts.item(row, 1).text() == want, timeout=2000)
    qtbot.wait(400)  # nothing more is coming
    assert sorted(calls) == sorted(set(calls)) and "LO" in calls  # each channel once


def test_a_rate_typed_with_a_decimal_comma_is_that_rate(qtbot):
    win = make_window(qtbot)
    doc, panel = win.doc, win.recordings
    panel.rate.setFocus()
    qtbot.keyClicks(panel.rate, "12,5")
    assert panel.rate.text() == "12.5"  # the comma becomes the point as it is typed
    qtbot.keyClick(panel.rate, QtCore.Qt.Key.Key_Return)
    assert doc.session.recordings[0].rate_override == 12.5
    # 0 is no rate: refused, the field shows the rate as it is
    panel.rate.selectAll()
    qtbot.keyClicks(panel.rate, "0")
    qtbot.keyClick(panel.rate, QtCore.Qt.Key.Key_Return)
    assert doc.session.recordings[0].rate_override == 12.5 and panel.rate.text() == "12.5"


def test_a_recording_without_phones_says_it_is_shown_only(qtbot):
    from core.loaders import load_recording
    from tests.paths import DATA

    ag = load_recording(DATA / "ag501" / "0021.pos")
    assert not ag.phones
    win = make_window(qtbot, recordings=[ag])
    panel = win.recordings
    # the name's line says so; the next one is what its loading noticed
    assert recording_cell(panel, 0, "role") == "none"
    assert "neither fits nor validates" in recording_cell(
        panel, 0, "name", QtCore.Qt.ItemDataRole.ToolTipRole)
    assert not panel.role.isEnabled() and not panel.span.isEnabled()


def test_another_session_fills_the_fit_and_validation_table_at_once(qtbot):
    from tests.gui_support import mocha_recording

    win = make_window(qtbot)
    doc, parts = win.doc, win.errors.parts
    before = parts.item(0, 1).text()
    mocha = mocha_recording()
    session = Session.new(doc.preset)
    from core.session import RecordingRef

    session.add(RecordingRef(mocha.path.as_posix()))
    doc.reset(session, list(zip(session.recordings, [mocha], strict=True)))
    # no waiting: the rows are the new recording's figures
    want = metrics.recording_errors(doc.preset, mocha, ["LO"])["LO"].rmse_mm
    row = next(r for r in range(parts.rowCount()) if parts.item(r, 0).text() == "LO")
    assert parts.item(row, 1).text() == f"{want:.2f}" != before
