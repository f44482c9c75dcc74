"""The Refinement panel's progress bar: a selection counts its candidates' fits done of all
its folds' and its refit's, a refinement its iterations; Cancel stops either cleanly and
leaves the document as it was. SYNTHETIC utterances (cross-validation needs five; the
bundle has three), lip opening only, two candidates: a small problem."""

from __future__ import annotations

import pytest

pytest.importorskip("PySide6")
pytest.importorskip("pytestqt")

from PySide6 import QtCore  # noqa: E402

pytestmark = pytest.mark.usefixtures("isolated_settings")


def _window(qtbot, tmp_path, max_iter=15):
    from core.options import RefineOptions
    from core.selection import TARGETS, Candidate
    from tests.gui_support import synthetic_corpus_window

    win, _ = synthetic_corpus_window(qtbot, tmp_path)
    panel = win.refinement
    panel.refine_options = lambda: RefineOptions(channels=["LO"], max_iter=max_iter)
    panel.selection_grid = [Candidate(1e4, "phoneme", TARGETS),
                            Candidate(1e2, "phoneme", TARGETS)]
    return win, panel


def test_cross_validation_shows_its_fits_done_and_cancel_leaves_the_document(qtbot, tmp_path,
                                                                              monkeypatch):
    import threading

    from core.solvers import Status
    from gui.refine_worker import RefineWorker

    # The worker waits at its report of the fourth fit until Cancel was pressed: the fits
    # are fast enough to end the whole selection between two of the window's polls
    pressed = threading.Event()
    report = RefineWorker._progress

    def held(self, info):
        stop = report(self, info)  # the window's next poll shows it
        if info.get("total") == 12 and info.get("done", 0) >= 4:
            pressed.wait(60)
            stop = self.cancel_event.is_set()
        return stop

    monkeypatch.setattr(RefineWorker, "_progress", held)
    win, panel = _window(qtbot, tmp_path)
    before = win.doc.session.preset.to_json()
    undo = win.doc.undo_stack.count()
    seen: list[tuple[str, str]] = []
    armed: list[int] = []

    def cancel_in_the_third_fold(value: int) -> None:
        # Cancel is pressed as the bar reaches 4 of 12 (the panel says what the bar counts
        # before it sets the value), then the worker goes on
        if value >= 4 and not armed:
            armed.append(value)
            seen.append((panel.progress.text(), panel.refine_status.text()))
            qtbot.mouseClick(panel.cancel_btn, QtCore.Qt.MouseButton.LeftButton)
            pressed.set()

    panel.progress.valueChanged.connect(cancel_in_the_third_fold)
    qtbot.mouseClick(panel.select_btn, QtCore.Qt.MouseButton.LeftButton)
    assert panel.progress.isVisible() and panel.cancel_btn.isEnabled()
    # five folds and the refit, two candidates each: 12 fits; cancelled in the third fold
    qtbot.waitUntil(lambda: panel.worker is None, timeout=180_000)
    assert panel.progress.maximum() == 12 and seen
    text, status = seen[0]
    assert text == f"{int(text.split()[0])} of 12 fits" and int(text.split()[0]) >= 4
    assert "Cross-validating" in status
    res = win.doc.proposal
    assert res is not None and res.status is Status.CANCELLED
    assert win.doc.session.preset.to_json() == before and win.doc.undo_stack.count() == undo
    assert not panel.progress.isVisible() and panel.select_btn.isEnabled()


def test_a_refinement_shows_its_iterations_of_the_cap(qtbot, tmp_path):
    win, panel = _window(qtbot, tmp_path, max_iter=200)
    seen = []
    panel.progress.valueChanged.connect(lambda v: seen.append((v, panel.progress.maximum())))
    qtbot.mouseClick(panel.refine_btn, QtCore.Qt.MouseButton.LeftButton)
    qtbot.waitUntil(lambda: panel.worker is None, timeout=180_000)
    assert win.doc.proposal is not None and win.doc.proposal.ok
    assert seen and all(m == 200 for _, m in seen) and max(v for v, _ in seen) >= 2
    assert panel.progress.format() == "%v of %m iterations"
