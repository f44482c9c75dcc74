"""Shared pieces of the GUI tests: the bundled real recordings, a shown window, real mouse
input, and one synthetic recording for what only synthetic data can show.

Imported by ``tests/test_gui*.py`` (``from tests.gui_support import ...``), so the rest of the
suite never imports Qt; their fixture ``isolated_settings`` is in ``tests/conftest.py``.

By default a window shows the real HPRC sentence ``data/hprc/F01_B01_S01_R01_N.mat`` ("the
birch canoe slid on the smooth planks", ARPAbet labels ``DH AH0 B ER1 ...``) under the HPRC
demo session ``sessions/hprc.json`` (the demo preset ``sessions/demo_preset.json``, its bounds
and settings). Recordings are loaded once per test run and shared read-only.
"""

from __future__ import annotations

import dataclasses
import functools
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
from tests.paths import DEMO_PRESET, HPRC, HPRC_SESSION, MOCHA  # noqa: E402


@functools.cache
def _load(path: Path) -> Any:
    from core.loaders import load_recording

    if not path.exists():
        pytest.skip(f"{path} is not bundled")
    return load_recording(path)


def hprc_recording() -> Any:
    """The real HPRC recording (loaded once; do not modify it)."""
    return _load(HPRC)


def mocha_recording() -> Any:
    """The real MOCHA-TIMIT recording fsew0_001 (loaded once; do not modify it)."""
    return _load(MOCHA)


def demo_preset() -> Preset:
    """A fresh copy of the demo preset (phonetic rules of thumb, not fitted)."""
    return _demo_preset().copy()


@functools.cache
def _demo_preset() -> Preset:
    return Preset.load(DEMO_PRESET)


def hprc_session() -> Any:
    """A fresh, unsaved copy of the HPRC demo session (its recording by absolute path, so a
    test can never write over the bundled session file)."""
    from core.session import Session

    s = Session.load(HPRC_SESSION)
    s.recordings = [dataclasses.replace(r, path=s.resolve(r).as_posix()) for r in s.recordings]
    s.path = None
    return s


# -- synthetic data: only where a known answer is the point ---------------------------------
@dataclass
class Seg:
    label: str
    start: float
    end: float


@dataclass
class SynthRecording:
    """A recording made by the model itself plus noise: the shape core's Recording has."""

    path: Path
    phones: list[Any]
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
    rate_override: float | None = None
    warnings: list[str] = field(default_factory=list)

    @property
    def duration(self) -> float:
        return float(self.times[-1] - self.times[0])

    @property
    def end(self) -> float:
        return float(self.times[-1]) + 1.0 / self.rate

    @property
    def n_frames(self) -> int:
        return int(self.times.size)


def synthetic_on_hprc(truth: Preset, channels: tuple[str, ...] = ("LO",), noise_mm: float = 0.1,
                      seed: int = 0) -> SynthRecording:
    """The model's own trajectory under ``truth`` on the HPRC sentence's segmentation, time
    base and rest values, plus Gaussian noise: a recording whose answer is known. It has the
    real recording's shape, so a refinement of it reuses the real one's compiled functions."""
    real = hprc_recording()
    rng = np.random.default_rng(seed)
    chans = {ch: synthesis.trajectory(truth, real.phones, real.times, ch) + real.rest[ch]
             + rng.normal(0.0, noise_mm, real.times.size) for ch in channels}
    return SynthRecording(Path("synthetic_on_hprc.synthetic"), list(real.phones),
                          np.asarray(real.times), chans, {ch: real.rest[ch] for ch in channels},
                          rate=real.rate)


def make_window(qtbot: Any, recordings: list[Any] | None = None, session: Any = None) -> Any:
    """A shown main window.

    By default: the real HPRC recording under the HPRC demo session. ``recordings=[]``: an
    empty new session (to open files into). Other ``recordings`` go under ``session`` (by
    default a new session with the demo preset).
    """
    from core.session import Session
    from gui.app import application
    from gui.document import Document
    from gui.main_window import MainWindow

    application()
    if recordings is None:
        session = session or hprc_session()
        recordings = [hprc_recording()]
    elif session is None:
        session = Session.new(demo_preset()) if recordings else Session.new()
    from core.session import RecordingRef

    for rec in recordings[len(session.recordings):]:  # a synthetic recording has no file
        session.add(RecordingRef(rec.path.as_posix()))
    doc = Document(session, list(zip(session.recordings, recordings, strict=True)))
    doc._reset_selection()
    win = MainWindow(doc, autosave=False)
    qtbot.addWidget(win)
    win.resize(1700, 1000)
    win.show()
    qtbot.waitExposed(win)
    settle()
    return win


def settle() -> None:
    """Let the window finish what it posted (layout, deferred redraws) before the mouse is
    aimed at something in it."""
    for _ in range(3):
        QtWidgets.QApplication.processEvents()


# -- real mouse input ---------------------------------------------------------------------
def send_mouse(widget: QtWidgets.QWidget, kind: QtCore.QEvent.Type, pos: QtCore.QPointF,
               buttons: QtCore.Qt.MouseButton,
               modifiers: QtCore.Qt.KeyboardModifier = QtCore.Qt.KeyboardModifier.NoModifier,
               ) -> None:
    button = (QtCore.Qt.MouseButton.LeftButton
              if kind != QtCore.QEvent.Type.MouseMove else QtCore.Qt.MouseButton.NoButton)
    glob = QtCore.QPointF(widget.mapToGlobal(pos.toPoint()))
    ev = QtGui.QMouseEvent(kind, pos, glob, button, buttons, modifiers)
    QtWidgets.QApplication.sendEvent(widget, ev)


def mouse_move_gap_s() -> float:
    """The time between two mouse moves for pyqtgraph to take both: it drops moves that
    follow the previous one by less than 1 / ``mouseRateLimit`` (a mouse reports at most a
    few hundred a second)."""
    import pyqtgraph as pg

    rate = pg.getConfigOption("mouseRateLimit")
    return 1.0 / rate + 0.002 if rate > 0 else 0.0


def mouse_drag(widget: QtWidgets.QWidget, start: QtCore.QPointF, end: QtCore.QPointF,
               steps: int = 8, between: Any = None,
               modifiers: QtCore.Qt.KeyboardModifier = QtCore.Qt.KeyboardModifier.NoModifier,
               ) -> None:
    """Press at ``start``, move in steps to ``end`` with the left button held, release; the
    moves as far apart in time as a mouse's (:func:`mouse_move_gap_s`).

    ``between(k)`` runs after each move (to look at the live state mid-drag)."""
    import time

    left = QtCore.Qt.MouseButton.LeftButton
    gap = mouse_move_gap_s()
    time.sleep(gap)
    send_mouse(widget, QtCore.QEvent.Type.MouseMove, start, QtCore.Qt.MouseButton.NoButton,
               modifiers)
    send_mouse(widget, QtCore.QEvent.Type.MouseButtonPress, start, left, modifiers)
    for k in range(1, steps + 1):
        p = start + (end - start) * (k / steps)
        time.sleep(gap)
        send_mouse(widget, QtCore.QEvent.Type.MouseMove, p, left, modifiers)
        QtWidgets.QApplication.processEvents()
        if between is not None:
            between(k)
    send_mouse(widget, QtCore.QEvent.Type.MouseButtonRelease, end,
               QtCore.Qt.MouseButton.NoButton, modifiers)
    QtWidgets.QApplication.processEvents()


def view_to_widget(plot_widget: Any, plot_item: Any, x: float, y: float) -> QtCore.QPointF:
    """Where the data point (x, y) of ``plot_item`` is in ``plot_widget``'s viewport."""
    scene = plot_item.getViewBox().mapViewToScene(QtCore.QPointF(x, y))
    return QtCore.QPointF(plot_widget.mapFromScene(scene))


def shown_text(label: QtWidgets.QLabel) -> str:
    """A label's text as the user reads it (rich text without its markup, a line a line)."""
    doc = QtGui.QTextDocument()
    doc.setHtml(label.text())
    return doc.toPlainText().replace("\u2028", "\n")


# -- the Recordings table -------------------------------------------------------------------
def recording_cell(panel: Any, row: int, column: str,
                   role: QtCore.Qt.ItemDataRole = QtCore.Qt.ItemDataRole.DisplayRole) -> Any:
    """What the Recordings table shows in ``row`` (as shown: filtered, sorted) under the
    header ``column`` (a tooltip, an icon with ``role``)."""
    from gui.recordings_model import COLUMNS

    return panel.proxy.index(row, COLUMNS.index(column)).data(role)


def click_recording(qtbot: Any, panel: Any, row: int, column: str = "name") -> None:
    """Click the Recordings table's ``row`` (as shown) in ``column``."""
    from gui.recordings_model import COLUMNS

    table = panel.table
    rect = table.visualRect(panel.proxy.index(row, COLUMNS.index(column)))
    qtbot.mouseClick(table.viewport(), QtCore.Qt.MouseButton.LeftButton, pos=rect.center())


def synthetic_corpus_window(qtbot: Any, tmp_path: Any) -> tuple[Any, Any]:
    """A shown window over a SYNTHETIC corpus of six utterances of LO made from the demo
    preset (cross-validation needs five; the bundle has three), and that preset (the truth
    and the seed)."""
    from bench.synthetic_corpus import CorpusSpec, make_corpus
    from core.preset import Preset
    from core.session import Session
    from tests.paths import DEMO_PRESET

    seed = Preset.load(DEMO_PRESET)
    corpus = make_corpus(tmp_path / "SYNTHETIC-corpus", seed,
                         CorpusSpec(n_utterances=6, channels=("LO",), words=(3, 5), seed=5))
    session = Session.new(seed.copy())
    session.path = corpus.folder / "SYNTHETIC-session.json"
    recs = [session.add_recording(p) for p in corpus.paths]
    return make_window(qtbot, recordings=recs, session=session), seed
