"""What to fit and how far the fit may go: :class:`RefineOptions`, checked field by field."""

from __future__ import annotations

import math
import numbers
from collections.abc import Mapping, Sequence
from dataclasses import asdict, dataclass, field, fields
from typing import TYPE_CHECKING, Any

from .params import CHANNELS, PARAM_SPECS
from .phonemes import LEVELS

if TYPE_CHECKING:
    from .solvers import Solver

#: the solver backends (see :func:`core.solvers.solver_for`)
BACKENDS = ("jaxopt", "scipy")

#: the relative spread of speech rates over which a fit frees the targets' rate dependence
RATE_SPREAD = 0.1

#: how a refinement shares values between phonemes: each its own, one value per phoneme
#: class, or one shift per class (the members move together and keep their differences)
TIES = ("phoneme", "class", "shift")


@dataclass
class RefineOptions:
    """What to fit and how far the fit may go.

    ``channels``: channels to fit. ``backend``: ``"jaxopt"`` (Levenberg-Marquardt) or
    ``"scipy"`` (trust-region reflective), see :meth:`solver`. ``max_iter``: iteration cap
    (scipy: evaluations). ``max_time_s``: wall-time cap (None = none). ``reg_lambda``: the
    prior's strength, the pull towards the seed, in frames' worth of evidence: moving one
    parameter by its trust half-width costs as much as ``reg_lambda`` frames each off by one
    noise sd (see :mod:`core.refine`); it does not grow with the data, so with more data the
    data win. ``noise_mm``: the noise level (sd, mm) the data term is weighed by: one for
    every channel, or per channel (``{"LO": 0.5}``, the others estimated); None = estimated
    per channel from the fit's residuals (:meth:`noise_of`). ``min_tokens``: a phoneme with
    fewer tokens than this in the fitted data (on a channel) gets no values of its own there:
    it moves with the other sparse phonemes of its class, the narrowest class with that many
    tokens among them, or stays at the seed. ``trust``: per-parameter-name default trust
    half-widths overriding :data:`core.session.DEFAULT_TRUST`; ``trust_scale`` multiplies the
    defaults (log-scale ones: raises the factor to that power); a session's per-parameter
    ``trust`` wins over both. ``n_starts``: 1 = the seed only; more adds starts perturbed
    uniformly within ``perturb`` times the trust half-width, drawn with ``random_seed``; the
    best is kept. ``tie``: ``"phoneme"`` (every phoneme its own values), ``"class"`` (phonemes
    of one class at ``tie_level``, see :mod:`core.phonemes`, share them; the preset's other
    members of a fitted class take them too) or ``"shift"`` (the members of a class, the
    preset's other members too, move by one shift: the same mm for a target, the same factor
    for a rate, so that what the data say about some members carries over to the rest while
    the seed's differences between them stay). ``adapt_offset``: every recording gets its own
    offset per channel, fitted with the phonemes' values (speaker-adaptive fitting; the phonemes
    then describe the phonemes, not a recording's rest error); None = when there are several
    recordings. ``ftol``: relative cost decrease at which an accepted step counts as converged.
    ``corr_threshold``: |r| above which a parameter pair is reported as strongly correlated.
    ``damping``: Levenberg-Marquardt's initial damping, relative to the largest diagonal entry
    of J^T J (jaxopt backend). ``t_first``: first fit the targets alone (the trajectory is
    linear in them, so this stage converges in a few iterations), then everything free from
    there; this keeps the full fit from wandering off while the targets are still far off.
    ``max_rate_hz``: the fit uses every k-th frame of a recording sampled faster than this (lip
    movements have no energy above ~15 Hz, so 100 Hz loses nothing the model can follow); the
    errors before and after are always reported on all frames. None = every frame.
    """

    channels: list[str] = field(default_factory=lambda: ["LO"])
    backend: str = "jaxopt"
    max_iter: int = 200
    max_time_s: float | None = 120.0
    reg_lambda: float = 0.0
    noise_mm: float | dict[str, float] | None = None
    min_tokens: int = 5
    trust: dict[str, float] = field(default_factory=dict)
    trust_scale: float = 1.0
    n_starts: int = 1
    random_seed: int = 0
    perturb: float = 0.5
    ftol: float = 1e-9
    corr_threshold: float = 0.9
    t_first: bool = True
    damping: float = 1e-6
    max_rate_hz: float | None = 100.0
    tie: str = "phoneme"
    tie_level: str = "narrow"
    adapt_offset: bool | None = None
    guard_validation: bool = True
    fit_rate: bool | None = None

    def rates_fitted(self, rates: list[float]) -> bool:
        """Whether the fit frees every phoneme's ``T_rate`` (how its target follows the speech
        rate, SPEC section 1): :attr:`fit_rate`, or (None) when the fitted recordings' rates
        differ by more than :data:`RATE_SPREAD` of their mean."""
        if self.fit_rate is not None:
            return self.fit_rate
        if len(rates) < 2:
            return False
        return (max(rates) - min(rates)) > RATE_SPREAD * (sum(rates) / len(rates))

    def noise_of(self, channel: str) -> float | None:
        """The noise sd (mm) set for ``channel`` (None: the fit estimates it)."""
        if isinstance(self.noise_mm, dict):
            v = self.noise_mm.get(channel)
            return None if v is None else float(v)
        return None if self.noise_mm is None else float(self.noise_mm)

    def to_json(self) -> dict[str, Any]:
        return asdict(self)

    def offsets_fitted(self, n_recordings: int) -> bool:
        """Whether the fit gives every recording its own offset per channel
        (:attr:`adapt_offset`; None = when there are several recordings)."""
        return n_recordings > 1 if self.adapt_offset is None else self.adapt_offset

    @classmethod
    def from_json(cls, data: Mapping[str, Any]) -> RefineOptions:
        """Options from :meth:`to_json` output; missing fields get their defaults.

        ValueError naming the field for an unknown field, a wrong type or a value out of
        range."""
        if not isinstance(data, Mapping):
            raise ValueError(f"refinement options must be an object, not {data!r}")
        known = {f.name for f in fields(cls)}
        unknown = sorted(set(data) - known)
        if unknown:
            raise ValueError(f"unknown refinement option {unknown[0]!r}")
        d = dict(data)
        if isinstance(d.get("channels"), tuple):
            d["channels"] = list(d["channels"])
        for k in ("trust", "noise_mm"):
            if k in d and isinstance(d[k], Mapping):
                d[k] = dict(d[k])
        options = cls(**d)
        options.check()
        return options

    @classmethod
    def from_settings(cls, settings: RefineOptions | Mapping[str, Any] | None = None,
                      channels: Sequence[str] | None = None, **overrides: Any) -> RefineOptions:
        """Options from a session's ``settings`` (unknown keys ignored), then ``overrides``
        (None = keep) and ``channels``."""
        known = {f.name for f in fields(cls)}
        if isinstance(settings, RefineOptions):
            settings = settings.to_json()
        merged = dict(settings or {})
        merged.update({k: v for k, v in overrides.items() if v is not None})
        if channels is not None:
            merged["channels"] = list(channels)
        return cls(**{k: v for k, v in merged.items() if k in known})

    def solver(self) -> Solver:
        """The solver of :attr:`backend` (with this :attr:`damping`)."""
        from .solvers import solver_for  # jax is loaded only when a fit runs

        return solver_for(self.backend, damping=self.damping)

    def check(self) -> None:
        """ValueError naming the field for options that make no sense (wrong type, out of
        range, unknown backend, channel or parameter)."""
        if not isinstance(self.channels, list) or not all(
                isinstance(c, str) for c in self.channels):
            raise ValueError(f"channels must be a list of channel names, not {self.channels!r}")
        bad = [c for c in self.channels if c not in CHANNELS]
        if bad:
            raise ValueError(f"unknown channel {bad[0]!r} (known: {', '.join(CHANNELS)})")
        if not self.channels:
            raise ValueError("no channel to fit")
        if not isinstance(self.backend, str) or self.backend not in BACKENDS:
            raise ValueError(f"unknown backend {self.backend!r} (expected one of "
                             f"{', '.join(BACKENDS)})")
        if self.tie not in TIES:
            raise ValueError(f"tie must be one of {', '.join(TIES)}, not {self.tie!r}")
        if self.tie_level not in LEVELS[1:]:  # "phoneme" would be no tie at all
            raise ValueError(f"tie_level must be one of {', '.join(LEVELS[1:])}, "
                             f"not {self.tie_level!r}")
        if self.fit_rate is not None and not isinstance(self.fit_rate, bool):
            raise ValueError(f"fit_rate must be true, false or null, not {self.fit_rate!r}")
        if not isinstance(self.guard_validation, bool):
            raise ValueError(f"guard_validation must be true or false, "
                             f"not {self.guard_validation!r}")
        if self.adapt_offset is not None and not isinstance(self.adapt_offset, bool):
            raise ValueError(f"adapt_offset must be true, false or null, "
                             f"not {self.adapt_offset!r}")
        _integer("max_iter", self.max_iter, 1, 100_000)
        _integer("n_starts", self.n_starts, 1, 64)
        _integer("random_seed", self.random_seed, 0, None)
        _number("max_time_s", self.max_time_s, "> 0", lambda v: v > 0, allow_none=True)
        _number("reg_lambda", self.reg_lambda, ">= 0", lambda v: v >= 0)
        if isinstance(self.noise_mm, dict):
            for ch, v in self.noise_mm.items():
                if ch not in CHANNELS:
                    raise ValueError(f"noise_mm: unknown channel {ch!r}")
                _number(f"noise_mm[{ch!r}]", v, "> 0", lambda v: v > 0)
        else:
            _number("noise_mm", self.noise_mm, "> 0, a channel's, or None to estimate it",
                    lambda v: v > 0, allow_none=True)
        _integer("min_tokens", self.min_tokens, 1, 10_000)
        _number("trust_scale", self.trust_scale, "in (0, 10]", lambda v: 0 < v <= 10)
        _number("perturb", self.perturb, ">= 0", lambda v: v >= 0)
        _number("ftol", self.ftol, "in (0, 1)", lambda v: 0 < v < 1)
        _number("corr_threshold", self.corr_threshold, "in (0, 1]", lambda v: 0 < v <= 1)
        _number("damping", self.damping, "> 0", lambda v: v > 0)
        _number("max_rate_hz", self.max_rate_hz, "> 0 (or None for every frame)",
                lambda v: v > 0, allow_none=True)
        if not isinstance(self.t_first, bool):
            raise ValueError(f"t_first must be true or false, not {self.t_first!r}")
        if not isinstance(self.trust, dict):
            raise ValueError(f"trust must be an object of parameter widths, not {self.trust!r}")
        for n, t in self.trust.items():
            if n not in PARAM_SPECS:
                raise ValueError(f"trust: {n!r} must be a known parameter with a positive width")
            _number(f"trust[{n!r}]", t, "> 0", lambda v: v > 0)


def _integer(name: str, v: Any, lo: int, hi: int | None) -> None:
    ok = (isinstance(v, numbers.Integral) and not isinstance(v, bool) and v >= lo
          and (hi is None or v <= hi))
    if not ok:
        where = f"{lo}..{hi}" if hi is not None else f">= {lo}"
        raise ValueError(f"{name} must be an integer {where}, not {v!r}")


def _number(name: str, v: Any, rule: str, test: Any, allow_none: bool = False) -> None:
    if v is None and allow_none:
        return
    ok = (isinstance(v, numbers.Real) and not isinstance(v, bool) and math.isfinite(v)
          and test(v))
    if not ok:
        raise ValueError(f"{name} must be a finite number {rule}, not {v!r}")
