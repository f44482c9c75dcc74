"""The refinement settings of the session, as a form in the Refinement panel: the channels
to fit, the pull towards the seed (λ), how phonemes share values, per-recording offsets, the
iteration and time caps and the number of starts. Every change is one undo step and is saved
with the session (:attr:`core.session.Session.settings`)."""

from __future__ import annotations

import dataclasses

from PySide6 import QtCore, QtWidgets

from core.options import TIES
from core.params import CHANNELS
from core.phonemes import LEVELS

from .commands import SetSettings
from .document import Document

#: the offsets choice and the value of ``RefineOptions.adapt_offset`` it stands for
OFFSETS: dict[str, bool | None] = {"auto": None, "on": True, "off": False}

_TIPS = {
    "reg_lambda": "λ: the prior's strength, how strongly the fit is pulled towards the seed, "
                  "in frames' worth of evidence: moving a parameter by its trust half-width "
                  "costs as much as λ frames each one noise sd off (0 = no pull). It does not "
                  "grow with the data: with more utterances the data win",
    "noise_mm": "the noise sd (mm) the data are weighed by, on every fitted channel; "
                "estimated: from the fit's own residuals",
    "min_tokens": "a phoneme with fewer tokens than this in the fitted data gets no values of "
                  "its own: it moves with its class's sparse phonemes, or keeps the seed",
    "tie": "phoneme: every phoneme its own values; class: phonemes of one class share them "
           "(for sparse data); shift: the phonemes of a class move together by one shift and "
           "keep their differences (what some tokens show carries over to the others)",
    "tie_level": "the classes that class and shift use, from the most specific (narrow: place "
                 "and manner; height, backness and rounding) to the most general (kind: "
                 "consonant or vowel)",
    "adapt_offset": "a per-recording offset per channel fitted with the phonemes' values "
                    "(speaker-adaptive fitting); auto: on with several fit recordings",
    "max_iter": "the iteration cap of one refinement",
    "max_time_s": "the wall-time cap of one refinement (or of the whole model selection)",
    "n_starts": "1: start from the current values only; more: also from perturbed starts, "
                "keeping the best",
}


class RefineSettings(QtWidgets.QWidget):
    """A form over the document's :attr:`~core.session.Session.settings`."""

    def __init__(self, doc: Document, parent: QtWidgets.QWidget | None = None) -> None:
        super().__init__(parent)
        self.doc = doc
        self.channels = {ch: QtWidgets.QCheckBox(ch) for ch in CHANNELS}
        for ch, box in self.channels.items():
            box.setObjectName(f"fit_channel_{ch}")
            box.setToolTip(f"fit channel {ch}")
            box.toggled.connect(self._on_channels)
        self.reg_lambda = QtWidgets.QDoubleSpinBox()
        self.reg_lambda.setRange(0.0, 1e8)
        self.reg_lambda.setDecimals(1)
        self.reg_lambda.setStepType(QtWidgets.QAbstractSpinBox.StepType.AdaptiveDecimalStepType)
        self.noise = QtWidgets.QDoubleSpinBox()
        self.noise.setRange(0.0, 100.0)
        self.noise.setDecimals(2)
        self.noise.setSingleStep(0.05)
        self.noise.setSuffix(" mm")
        self.noise.setSpecialValueText("estimated")
        self.min_tokens = QtWidgets.QSpinBox()
        self.min_tokens.setRange(1, 10_000)
        self.tie = QtWidgets.QComboBox()
        self.tie.addItems(list(TIES))
        self.tie_level = QtWidgets.QComboBox()
        self.tie_level.addItems(list(LEVELS[1:]))
        self.offsets = QtWidgets.QComboBox()
        self.offsets.addItems(list(OFFSETS))
        self.max_iter = QtWidgets.QSpinBox()
        self.max_iter.setRange(1, 100_000)
        self.max_time = QtWidgets.QDoubleSpinBox()
        self.max_time.setRange(0.0, 86_400.0)
        self.max_time.setDecimals(0)
        self.max_time.setSuffix(" s")
        self.max_time.setSpecialValueText("no cap")
        self.n_starts = QtWidgets.QSpinBox()
        self.n_starts.setRange(1, 64)
        fields: dict[str, QtWidgets.QWidget] = {
            "reg_lambda": self.reg_lambda, "noise_mm": self.noise,
            "min_tokens": self.min_tokens, "tie": self.tie, "tie_level": self.tie_level,
            "adapt_offset": self.offsets,
            "max_iter": self.max_iter, "max_time_s": self.max_time, "n_starts": self.n_starts}
        for name, w in fields.items():
            w.setObjectName(f"setting_{name}")
            w.setToolTip(_TIPS[name])
        for spin in (self.reg_lambda, self.noise, self.min_tokens, self.max_iter,
                     self.max_time, self.n_starts):
            spin.setKeyboardTracking(False)
        self.reg_lambda.valueChanged.connect(lambda v: self._set("reg_lambda", float(v)))
        self.noise.valueChanged.connect(
            lambda v: self._set("noise_mm", float(v) if v > 0 else None))
        self.min_tokens.valueChanged.connect(lambda v: self._set("min_tokens", int(v)))
        self.tie.activated.connect(lambda k: self._set("tie", self.tie.itemText(k)))
        self.tie_level.activated.connect(
            lambda k: self._set("tie_level", self.tie_level.itemText(k)))
        self.offsets.activated.connect(
            lambda k: self._set("adapt_offset", OFFSETS[self.offsets.itemText(k)]))
        self.max_iter.valueChanged.connect(lambda v: self._set("max_iter", int(v)))
        self.max_time.valueChanged.connect(
            lambda v: self._set("max_time_s", float(v) if v > 0 else None))
        self.n_starts.valueChanged.connect(lambda v: self._set("n_starts", int(v)))
        self._lay_out()
        doc.settingsChanged.connect(self.refresh)
        self.refresh()

    def _lay_out(self) -> None:
        """Two pairs of label and field a row (three made the panel too wide for a laptop's
        screen), the channels under their label."""
        g = QtWidgets.QGridLayout(self)
        g.setContentsMargins(0, 0, 0, 0)
        row = QtWidgets.QHBoxLayout()
        row.setSpacing(2)
        row.addWidget(QtWidgets.QLabel("Fit channels:"))
        for box in self.channels.values():
            row.addWidget(box)
        row.addStretch(1)
        g.addLayout(row, 0, 0, 1, 4)
        tie = QtWidgets.QWidget()
        tie_row = QtWidgets.QHBoxLayout(tie)
        tie_row.setContentsMargins(0, 0, 0, 0)
        tie_row.setSpacing(2)
        tie_row.addWidget(self.tie)
        tie_row.addWidget(self.tie_level)
        pairs = (("λ:", self.reg_lambda), ("tie:", tie), ("noise:", self.noise),
                 ("min tokens:", self.min_tokens), ("offsets:", self.offsets),
                 ("iterations:", self.max_iter), ("time cap:", self.max_time),
                 ("starts:", self.n_starts))
        for k, (text, w) in enumerate(pairs):
            r, c = 1 + k // 2, 2 * (k % 2)
            g.addWidget(QtWidgets.QLabel(text), r, c)
            g.addWidget(w, r, c + 1)
        g.setColumnStretch(1, 1)
        g.setColumnStretch(3, 1)

    def refresh(self) -> None:
        """Show the session's settings."""
        s = self.doc.session.settings
        widgets = [*self.channels.values(), self.reg_lambda, self.noise, self.min_tokens,
                   self.tie, self.tie_level, self.offsets,
                   self.max_iter, self.max_time, self.n_starts]
        blockers = [QtCore.QSignalBlocker(w) for w in widgets]
        for ch, box in self.channels.items():
            box.setChecked(ch in s.channels)
        self.reg_lambda.setValue(s.reg_lambda)
        one = s.noise_mm if not isinstance(s.noise_mm, dict) else None
        self.noise.setValue(0.0 if one is None else one)
        self.noise.setEnabled(not isinstance(s.noise_mm, dict))  # per channel: in the file
        self.min_tokens.setValue(s.min_tokens)
        self.tie.setCurrentText(s.tie)
        self.tie_level.setCurrentText(s.tie_level)
        self.tie_level.setEnabled(s.tie != "phoneme")
        self.offsets.setCurrentText(next(k for k, v in OFFSETS.items() if v is s.adapt_offset))
        self.max_iter.setValue(s.max_iter)
        self.max_time.setValue(0.0 if s.max_time_s is None else s.max_time_s)
        self.n_starts.setValue(s.n_starts)
        del blockers

    def _on_channels(self) -> None:
        chosen = [ch for ch, box in self.channels.items() if box.isChecked()]
        if not chosen:  # at least one channel: put the tick back
            self.refresh()
            return
        self._set("channels", chosen)

    def _set(self, name: str, value: object) -> None:
        s = self.doc.session.settings
        new = dataclasses.replace(s, **{name: value})
        if new == s:
            return
        try:
            new.check()
        except ValueError as exc:
            QtWidgets.QToolTip.showText(self.mapToGlobal(QtCore.QPoint()), str(exc), self)
            self.refresh()
            return
        shown = ", ".join(value) if name == "channels" else value
        self.doc.undo_stack.push(SetSettings(self.doc, new, f"refinement {name}: {shown}"))
