"""The parameter panel: sliders, exact spin boxes, free/fixed flags and bounds.

Widgets bind both ways: a widget's signal pushes an undo command; the document's
``changed``/``boundChanged`` signals update the widgets under a signal blocker (no loops).
One slider drag is one undo step (its commands share a stroke token and merge).
"""

from __future__ import annotations

import dataclasses
import itertools
import math

from PySide6 import QtCore, QtWidgets

from core import units
from core.bounds import check_bound, outside_text
from core.params import PARAM_SPECS, VARIANTS, half_dominance_time
from core.values import check_value, value_range

from .commands import SetBound, SetParam, SetVariant
from .document import ALL, Document
from .value_boxes import BoundBox, fit_width, pass_undo_to_window

#: the parameters the panel shows, in order
PANEL_PARAMS = ("T", "dt", "a", "q_bw", "q_fw", "c_bw", "c_fw", "k_R", "b_bw", "b_fw",
                "p_bw", "p_fw")
SLIDER_STEPS = 1000
_strokes = itertools.count(1)

_HELP = {
    "T": "target: displacement from the channel's rest value. Drag a cross in the plot too.",
    "dt": "target time offset from the segment's midpoint (kept inside the segment).",
    "a": "dominance magnitude: how strongly this phoneme pulls the trajectory.",
    "q_bw": "backward dominance rate: larger = the dominance rises later (shorter "
            "anticipation). t\u00bd is the time before the target at which it is half.",
    "q_fw": "forward dominance rate: larger = the dominance falls sooner after the target. "
            "t\u00bd is the time after the target at which it is half.",
    "c_bw": "backward exponent: shape of the activation (1 = Cohen-Massaro exponential).",
    "c_fw": "forward exponent: shape of the release (1 = Cohen-Massaro exponential).",
    "k_R": "temporal resistance: 1 blocks coarticulation from the neighbours (bilabial "
           "closure reaches its target), 0 lets it spread.",
    "b_bw": "shape amplitude before the target (0 = no shape function).",
    "b_fw": "shape amplitude after the target (0 = no shape function).",
    "p_bw": "shape exponent before the target.",
    "p_fw": "shape exponent after the target.",
}


#: a log slider spans at most this ratio (3 decades) of its parameter's bounds
MAX_LOG_SPAN = 1000.0


def slider_range(name: str, lower: float, upper: float) -> tuple[float, float]:
    """The slider's span: the parameter's current bounds (its spec's range when they are
    degenerate); a log slider keeps at most :data:`MAX_LOG_SPAN`, its top end."""
    s = PARAM_SPECS[name]
    lo, hi = float(lower), float(upper)
    if not (math.isfinite(lo) and math.isfinite(hi)) or hi <= lo:
        lo, hi = (-30.0, 30.0) if name == "T" else (-0.15, 0.15) if name == "dt" else (
            s.lower, s.upper)
    if s.log_scale:
        lo = max(lo, hi / MAX_LOG_SPAN, 1e-12)
    return lo, hi


def to_slider(name: str, value: float, span: tuple[float, float]) -> int:
    lo, hi = span
    if PARAM_SPECS[name].log_scale:
        frac = (math.log(max(value, 1e-300)) - math.log(lo)) / (math.log(hi) - math.log(lo))
    else:
        frac = (value - lo) / (hi - lo)
    return int(round(min(max(frac, 0.0), 1.0) * SLIDER_STEPS))


def from_slider(name: str, pos: int, span: tuple[float, float]) -> float:
    lo, hi = span
    frac = pos / SLIDER_STEPS
    if PARAM_SPECS[name].log_scale:
        return float(math.exp(math.log(lo) + frac * (math.log(hi) - math.log(lo))))
    return float(round(lo + frac * (hi - lo), 9))


OUTSIDE_STYLE = "QDoubleSpinBox { background: #ffd6d6; }"


class ParamRow(QtCore.QObject):
    """The widgets of one parameter."""

    def __init__(self, panel: ParamPanel, name: str, grid: QtWidgets.QGridLayout,
                 row: int) -> None:
        super().__init__(panel)
        self.panel, self.name = panel, name
        spec = PARAM_SPECS[name]
        scale, unit = units.scale(name), units.unit(name)
        self.scale = scale
        tip = f"<b>{name}</b> \u2014 {spec.meaning}" + (f" ({unit})" if unit else "")
        tip += f"<br>{_HELP.get(name, '')}"
        self.label = QtWidgets.QLabel(name)
        self.label.setToolTip(tip)
        self.slider = QtWidgets.QSlider(QtCore.Qt.Orientation.Horizontal)
        self.slider.setRange(0, SLIDER_STEPS)
        self.slider.setPageStep(50)
        self.slider.setMinimumWidth(80)
        self.slider.setToolTip(tip + ("<br>log scale" if spec.log_scale else ""))
        self.slider.setObjectName(f"slider_{name}")
        self.spin = QtWidgets.QDoubleSpinBox()
        self.spin.setObjectName(f"spin_{name}")
        self.spin.setDecimals(units.DECIMALS.get(name, 3))
        self.spin.setKeyboardTracking(False)
        self.spin.setStepType(QtWidgets.QAbstractSpinBox.StepType.AdaptiveDecimalStepType)
        lo, hi = self._value_limits()
        self.spin.setRange(lo * scale, hi * scale)
        self.spin.setToolTip(tip)
        self.spin.setMinimumWidth(80)
        fit_width(self.spin, (spec.lower * scale, spec.upper * scale, -spec.upper * scale))
        self.unit = QtWidgets.QLabel(unit)
        self.info = QtWidgets.QLabel("")
        if name in ("q_bw", "q_fw"):
            self.info.setToolTip("half-dominance time: how far from the target the dominance "
                                 "falls to half (ms; s from 1 s)")
            self.info.setMinimumWidth(max(self.info.fontMetrics().horizontalAdvance(t)
                                          for t in units.HALF_TIME_WIDEST) + 4)
        self.free = QtWidgets.QCheckBox()
        self.free.setObjectName(f"free_{name}")
        self.free.setToolTip(f"free: the refinement may change {name}; unchecked = fixed")
        self.lower = self._bound_spin(f"lowest value the refinement may give {name}")
        self.upper = self._bound_spin(f"highest value the refinement may give {name}")
        for col, w in enumerate((self.label, self.slider, self.spin, self.unit, self.info,
                                 self.free, self.lower, self.upper)):
            grid.addWidget(w, row, col)
        self.slider.sliderPressed.connect(self._on_slider_pressed)
        self.slider.sliderReleased.connect(self._on_slider_released)
        self.slider.valueChanged.connect(self._on_slider)
        self.spin.valueChanged.connect(self._on_spin)
        self.free.toggled.connect(self._on_free)
        self.lower.valueChanged.connect(lambda v: self._on_bound("lower", v))
        self.upper.valueChanged.connect(lambda v: self._on_bound("upper", v))
        self.stroke: int | None = None
        self._shown: float | None = None
        s0 = PARAM_SPECS[name]
        self.span = slider_range(name, s0.lower, s0.upper)
        self.bounds = (-math.inf, math.inf)
        self.tip = tip
        for w in (self.spin, self.lower, self.upper):
            pass_undo_to_window(w)

    def _value_limits(self) -> tuple[float, float]:
        """Every value the model takes (the box never shows a clamped one), a rate's up to
        ten times the top of its default bounds."""
        s = PARAM_SPECS[self.name]
        lo, hi = value_range(self.name)
        return lo, (min(hi, s.upper * 10) if s.log_scale else hi)

    def _bound_spin(self, tip: str) -> QtWidgets.QDoubleSpinBox:
        w = BoundBox()
        w.setDecimals(units.DECIMALS.get(self.name, 3))
        w.setKeyboardTracking(False)
        w.setRange(-1e6, 1e6)  # wide: a bound the session refuses is typed, then refused
        w.setStepType(QtWidgets.QAbstractSpinBox.StepType.AdaptiveDecimalStepType)
        w.setToolTip(tip)
        w.setMinimumWidth(48)
        s = PARAM_SPECS[self.name]
        fit_width(w, (s.lower * self.scale, s.upper * self.scale))
        return w

    # -- model -> widgets -----------------------------------------------------------------
    def show_value(self, value: float) -> None:
        if value == self._shown:
            return  # nothing to repaint
        self._shown = value
        with QtCore.QSignalBlocker(self.slider), QtCore.QSignalBlocker(self.spin):
            if not self.slider.isSliderDown():
                self.slider.setValue(to_slider(self.name, value, self.span))
            self.spin.setValue(value * self.scale)
        self.mark_outside()

    def mark_outside(self) -> None:
        """The box is red, with a tooltip, while the value is outside its bounds."""
        if self._shown is None:
            return
        why = outside_text(self.name, self._shown, *self.bounds)
        self.spin.setStyleSheet(OUTSIDE_STYLE if why else "")
        self.spin.setToolTip(f"{self.tip}<br><b>{why}</b>" if why else self.tip)

    def show_bound(self, bound: object) -> None:
        with QtCore.QSignalBlocker(self.free), QtCore.QSignalBlocker(self.lower), \
                QtCore.QSignalBlocker(self.upper):
            self.free.setChecked(bool(bound.free))
            self.lower.setValue(float(bound.lower) * self.scale)
            self.upper.setValue(float(bound.upper) * self.scale)
            self.lower.setEnabled(bool(bound.free))
            self.upper.setEnabled(bool(bound.free))
        self.bounds = (float(bound.lower), float(bound.upper))
        for box in (self.lower, self.upper, self.spin):
            fit_width(box, (v * self.scale for v in self.bounds))
        span = slider_range(self.name, *self.bounds)
        if span != self.span:
            self.span = span
            value, self._shown = self._shown, None
            if value is not None:
                self.show_value(value)
        self.mark_outside()

    # -- widgets -> model (through undo commands) ------------------------------------------
    def _on_slider_pressed(self) -> None:
        self.stroke = next(_strokes)

    def _on_slider_released(self) -> None:
        self.stroke = None

    def _on_slider(self, pos: int) -> None:
        stroke = self.stroke if self.slider.isSliderDown() else None
        self.panel.push_value(self.name, from_slider(self.name, pos, self.span), stroke)

    def _on_spin(self, shown: float) -> None:
        self.panel.push_value(self.name, shown / self.scale, None)

    def _on_free(self, on: bool) -> None:
        self.panel.push_bound(self.name, free=on)

    def _on_bound(self, which: str, shown: float) -> None:
        self.panel.push_bound(self.name, **{which: shown / self.scale})


class ParamPanel(QtWidgets.QWidget):
    """Parameters of the selected phoneme on the selected channel."""

    #: a value or a bound typed was refused (why, in words)
    refused = QtCore.Signal(str)

    def __init__(self, doc: Document, parent: QtWidgets.QWidget | None = None) -> None:
        super().__init__(parent)
        self.doc = doc
        outer = QtWidgets.QVBoxLayout(self)
        outer.setContentsMargins(4, 4, 4, 4)
        form = QtWidgets.QFormLayout()
        self.phoneme = QtWidgets.QComboBox()
        self.phoneme.setObjectName("phoneme_combo")
        self.phoneme.setToolTip("model phoneme to tune (click a band or a target cross in the "
                                "plots to select it); # is the rest class")
        self.channel = QtWidgets.QComboBox()
        self.channel.setObjectName("channel_combo")
        self.channel.setToolTip("articulatory channel whose parameters are shown")
        self.variant = QtWidgets.QComboBox()
        self.variant.addItems(list(VARIANTS))
        self.variant.setToolTip("temporal-resistance extent rule: 'monotone' (w = 1 - k_R, the "
                                "default) or 'printed' (w = k_R, the paper's formula as printed)")
        form.addRow("Phoneme", self.phoneme)
        form.addRow("Channel", self.channel)
        form.addRow("Model variant", self.variant)
        outer.addLayout(form)
        self.occurrences = QtWidgets.QLabel("")
        self.occurrences.setWordWrap(True)
        self.occurrences.setStyleSheet("color: #555")
        outer.addWidget(self.occurrences)
        box = QtWidgets.QWidget()
        grid = QtWidgets.QGridLayout(box)
        grid.setContentsMargins(0, 0, 0, 0)
        grid.setHorizontalSpacing(6)
        grid.setVerticalSpacing(3)
        for col, text in enumerate(("", "", "value", "", "", "free", "lower", "upper")):
            h = QtWidgets.QLabel(f"<b>{text}</b>")
            grid.addWidget(h, 0, col)
        self.rows: dict[str, ParamRow] = {}
        for k, name in enumerate(PANEL_PARAMS):
            self.rows[name] = ParamRow(self, name, grid, k + 1)
        grid.setColumnStretch(1, 1)
        outer.addWidget(box)
        outer.addStretch(1)
        self.phoneme.currentTextChanged.connect(lambda ph: ph and self.doc.select(phoneme=ph))
        self.channel.currentTextChanged.connect(lambda ch: ch and self.doc.select(channel=ch))
        self.variant.currentTextChanged.connect(self._on_variant)
        doc.changed.connect(self._on_changed)
        doc.boundChanged.connect(self._on_bound_changed)
        doc.on_view_change(self.refresh)
        self.refresh()

    # -- model -> widgets -------------------------------------------------------------------
    def refresh(self) -> None:
        doc = self.doc
        with QtCore.QSignalBlocker(self.phoneme), QtCore.QSignalBlocker(self.channel), \
                QtCore.QSignalBlocker(self.variant):
            phon = doc.phonemes()
            if [self.phoneme.itemText(i) for i in range(self.phoneme.count())] != phon:
                self.phoneme.clear()
                self.phoneme.addItems(phon)
            self.phoneme.setCurrentText(doc.phoneme)
            chans = doc.channels()
            if [self.channel.itemText(i) for i in range(self.channel.count())] != chans:
                self.channel.clear()
                self.channel.addItems(chans)
            self.channel.setCurrentText(doc.channel)
            self.variant.setCurrentText(doc.preset.variant)
        rec = doc.recording
        if rec is not None:
            labels = sorted({s.label for s in rec.phones
                             if doc.preset.name_of(s.label) == doc.phoneme})
            n = sum(1 for s in rec.phones if doc.preset.name_of(s.label) == doc.phoneme)
            self.occurrences.setText(
                f"{n} segment(s) of this recording: labels {', '.join(labels) or '-'}"
                if n else "not in this recording")
        self.setEnabled(bool(doc.phoneme) and not doc.locked)
        for name in PANEL_PARAMS:
            self._show(name, force=True)
            self._show_bound(name)

    def _show(self, name: str, force: bool = False) -> None:
        doc = self.doc
        row = self.rows[name]
        if force:
            row._shown = None
        row.show_value(doc.value(doc.phoneme, doc.channel, name))
        if name in ("q_bw", "q_fw"):
            side = name[2:]
            q = doc.value(doc.phoneme, doc.channel, name)
            c = doc.value(doc.phoneme, doc.channel, f"c_{side}")
            row.info.setText(units.half_time_text(half_dominance_time(q, c)))

    def _show_bound(self, name: str) -> None:
        doc = self.doc
        try:
            b = doc.bound(doc.phoneme, doc.channel, name)
        except Exception:  # no session bounds: the row still tunes values
            for w in (self.rows[name].free, self.rows[name].lower, self.rows[name].upper):
                w.setEnabled(False)
            return
        self.rows[name].show_bound(b)

    def _on_changed(self, phoneme: str, channel: str) -> None:
        doc = self.doc
        if phoneme not in (ALL, doc.phoneme) or channel not in (ALL, doc.channel):
            return
        with QtCore.QSignalBlocker(self.variant):
            self.variant.setCurrentText(doc.preset.variant)
        for name in PANEL_PARAMS:
            self._show(name)
        if phoneme == ALL:
            for name in PANEL_PARAMS:
                self._show_bound(name)

    def _on_bound_changed(self, phoneme: str, channel: str, name: str) -> None:
        if (phoneme, channel) == (self.doc.phoneme, self.doc.channel) and name in self.rows:
            self._show_bound(name)

    # -- widgets -> model ---------------------------------------------------------------------
    def push_value(self, name: str, value: float, stroke: int | None) -> None:
        doc = self.doc
        old = doc.value(doc.phoneme, doc.channel, name)
        if value == old or doc.locked:
            return
        try:
            check_value(name, value)
        except ValueError as exc:
            self._show(name, force=True)
            QtWidgets.QToolTip.showText(self.rows[name].spin.mapToGlobal(QtCore.QPoint()),
                                        str(exc), self.rows[name].spin)
            self.refused.emit(str(exc))
            return
        doc.undo_stack.push(SetParam(doc, doc.phoneme, doc.channel, name, old, value, stroke))

    def push_bound(self, name: str, **change: object) -> None:
        doc = self.doc
        old = doc.bound(doc.phoneme, doc.channel, name)
        new = dataclasses.replace(old, **change)
        if new == old or doc.locked:
            return
        try:  # the session's own check, before an undo step is made of it
            check_bound(name, new, f"{name} of {doc.phoneme} on {doc.channel}")
        except ValueError as exc:
            self._show_bound(name)  # the boxes show the bound as it is
            row = self.rows[name]
            box = row.lower if "lower" in change else row.upper if "upper" in change \
                else row.free
            QtWidgets.QToolTip.showText(box.mapToGlobal(QtCore.QPoint()), str(exc), box)
            self.refused.emit(str(exc))
            return
        what = ", ".join(f"{k} = {v}" for k, v in change.items())
        doc.undo_stack.push(SetBound(doc, doc.phoneme, doc.channel, name, old, new,
                                     f"{name} of {doc.phoneme} on {doc.channel}: {what}"))

    def _on_variant(self, variant: str) -> None:
        doc = self.doc
        if variant and variant != doc.preset.variant:
            doc.undo_stack.push(SetVariant(doc, doc.preset.variant, variant))
