"""The window draws a preset keyed by the user's own symbols: the demo preset re-keyed in
Italian SAMPA on the real HPRC sentence relabelled in the same symbols."""

from __future__ import annotations

import dataclasses

import numpy as np
import pytest
from PySide6 import QtCore

from core import metrics
from core.session import Session
from tests.gui_support import demo_preset, hprc_recording, make_window
from tests.recordings import italian_labels, italian_preset

pytestmark = pytest.mark.usefixtures("isolated_settings")


def test_the_window_draws_an_italian_preset_on_italian_labels(qtbot):
    demo, rec = demo_preset(), hprc_recording()
    it_rec = dataclasses.replace(rec, phones=italian_labels(rec.phones, demo.label_map))
    win = make_window(qtbot, [it_rec], Session.new(italian_preset(demo)))
    cp = win.plots.plots["LO"]
    want = metrics.predicted_channel(demo, rec, "LO")  # the ARPAbet preset on ARPAbet labels
    assert np.ptp(want) > 5.0
    np.testing.assert_allclose(cp.model.yData, want, atol=1e-9)
    # the recording's symbols are the preset's entries: chosen in the panel, "b" is found in
    # the recording and its dominance curves are highlighted
    combo = win.panel.phoneme
    items = [combo.itemText(i) for i in range(combo.count())]
    assert {"a", "b", "m", "p"} <= set(items)
    combo.setFocus()
    while combo.currentText() != "b":
        qtbot.keyClick(combo, QtCore.Qt.Key.Key_Down if items.index(combo.currentText())
                       < items.index("b") else QtCore.Qt.Key.Key_Up)
    assert win.doc.phoneme == "b"
    qtbot.waitUntil(lambda: cp.curves.sel_x.size > 0)
    assert "segment(s) of this recording: labels b" in win.panel.occurrences.text()
