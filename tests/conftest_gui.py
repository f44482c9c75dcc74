"""Shared pieces of the GUI tests: isolated settings, synthetic recordings, real mouse input.

Imported by ``tests/test_gui*.py`` (``from conftest_gui import ...``); not a pytest conftest,
so the rest of the suite never imports Qt.
"""

from __future__ import annotations

import os
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

os.environ.setdefault("QT_QPA_PLATFORM", "offscreen")

import numpy as np  # noqa: E402
import pytest  # noqa: E402
from PySide6 import QtCore, QtGui, QtWidgets  # noqa: E402

from core import synthesis  # noqa: E402
from core.preset import Preset  # noqa: E402

#: the phone sequence of the synthetic recordings (ARPAbet, as HPRC labels it)
LABELS = "sil DH AH0 B ER1 CH K AH0 N UW1 S L IH1 D sil".split()


@dataclass
class Seg:
    label: str
    start: float
    end: float


@dataclass
class SynthRecording:
    """A recording made by the model itself plus noise: the shape core's Recording has."""

    path: Path
    phones: list[Seg]
    times: np.ndarray
    channels: dict[str, np.ndarray]
    rest: dict[str, float]
    rate: float = 100.0
    t0: float = 0.0
    format: str = "synthetic"
    words: list[Any] = field(default_factory=list)
    audio: Any = None
    audio_rate: Any = None
    mapping: Any = None
    speech_rate: float | None = None
    warnings: list[str] = field(default_factory=list)

    @property
    def duration(self) -> float:
        return float(self.times[-1] - self.times[0])


def true_preset() -> Preset:
    p = Preset()
    for ph, T in {"B": -8.0, "AH": 6.0, "ER": 2.0, "UW": 1.0, "IH": 3.0, "DH": 1.5}.items():
        p.set(ph, "LO", "T", T)
        p.set(ph, "ULP", "T", T / 3)
    p.set("B", "LO", "k_R", 1.0)
    p.set("AH", "LO", "q_fw", 40.0)
    return p


def synth_recording(name: str = "synth_a", seed: int = 0) -> SynthRecording:
    rng = np.random.default_rng(seed)
    d = rng.uniform(0.07, 0.12, len(LABELS))
    d[0] = d[-1] = 0.25
    e = np.cumsum(d)
    s = e - d
    phones = [Seg(lab, float(a), float(b)) for lab, a, b in zip(LABELS, s, e, strict=True)]
    times = np.arange(0.0, e[-1], 0.01)
    rest = {"LO": 22.0, "ULP": 8.0}
    tp = true_preset()
    chans = {ch: synthesis.trajectory(tp, phones, times, ch) + r
             + rng.normal(0.0, 0.15, times.size) for ch, r in rest.items()}
    return SynthRecording(Path(f"{name}.synthetic"), phones, times, chans, rest)


@pytest.fixture
def isolated_settings(tmp_path: Path, qapp: QtWidgets.QApplication,
                      monkeypatch: pytest.MonkeyPatch) -> Path:
    """QSettings and data folders in a temporary place (never the user's); questions (save
    changes? recover?) answered "discard"/"no" unless a test says otherwise."""
    monkeypatch.setattr(QtWidgets.QMessageBox, "question",
                        lambda *a, **k: QtWidgets.QMessageBox.StandardButton.Discard)
    QtCore.QStandardPaths.setTestModeEnabled(True)
    QtCore.QSettings.setPath(QtCore.QSettings.Format.IniFormat,
                             QtCore.QSettings.Scope.UserScope, str(tmp_path / "settings"))
    qapp.setOrganizationName("coartic-test")
    qapp.setApplicationName("coartic-test")
    return tmp_path


def make_window(qtbot: Any, recordings: list[Any] | None = None, session: Any = None) -> Any:
    """A shown main window over ``recordings`` (synthetic ones by default)."""
    from core.session import Session
    from gui.app import application
    from gui.document import Document
    from gui.main_window import MainWindow

    application()
    session = session or Session.new()
    doc = Document(session, recordings if recordings is not None else [synth_recording()])
    doc._reset_selection()
    win = MainWindow(autosave=False)
    qtbot.addWidget(win)
    win.set_document(doc)
    win.resize(1400, 900)
    win.show()
    qtbot.waitExposed(win)
    return win


# -- real mouse input ---------------------------------------------------------------------
def send_mouse(widget: QtWidgets.QWidget, kind: QtCore.QEvent.Type, pos: QtCore.QPointF,
               buttons: QtCore.Qt.MouseButton) -> None:
    button = (QtCore.Qt.MouseButton.LeftButton
              if kind != QtCore.QEvent.Type.MouseMove else QtCore.Qt.MouseButton.NoButton)
    glob = QtCore.QPointF(widget.mapToGlobal(pos.toPoint()))
    ev = QtGui.QMouseEvent(kind, pos, glob, button, buttons, QtCore.Qt.KeyboardModifier.NoModifier)
    QtWidgets.QApplication.sendEvent(widget, ev)


def mouse_drag(widget: QtWidgets.QWidget, start: QtCore.QPointF, end: QtCore.QPointF,
               steps: int = 8, between: Any = None) -> None:
    """Press at ``start``, move in steps to ``end`` with the left button held, release.

    ``between(k)`` runs after each move (to look at the live state mid-drag)."""
    left = QtCore.Qt.MouseButton.LeftButton
    send_mouse(widget, QtCore.QEvent.Type.MouseMove, start, QtCore.Qt.MouseButton.NoButton)
    send_mouse(widget, QtCore.QEvent.Type.MouseButtonPress, start, left)
    for k in range(1, steps + 1):
        p = start + (end - start) * (k / steps)
        send_mouse(widget, QtCore.QEvent.Type.MouseMove, p, left)
        QtWidgets.QApplication.processEvents()
        if between is not None:
            between(k)
    send_mouse(widget, QtCore.QEvent.Type.MouseButtonRelease, end,
               QtCore.Qt.MouseButton.NoButton)
    QtWidgets.QApplication.processEvents()


def view_to_widget(plot_widget: Any, plot_item: Any, x: float, y: float) -> QtCore.QPointF:
    """Where the data point (x, y) of ``plot_item`` is in ``plot_widget``'s viewport."""
    scene = plot_item.getViewBox().mapViewToScene(QtCore.QPointF(x, y))
    return QtCore.QPointF(plot_widget.mapFromScene(scene))
