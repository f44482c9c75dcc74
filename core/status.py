"""How a solve ended (:class:`Status`); free of jax, so that the window can use it."""

from __future__ import annotations

import enum


class Status(enum.StrEnum):
    """How a solve ended. The value is what sessions and reports write."""

    CONVERGED = "converged"
    MAX_ITER = "max_iter"
    TIME = "time"
    CANCELLED = "cancelled"
    NON_FINITE = "non_finite"
    FAILED = "failed"

    @property
    def usable(self) -> bool:
        """True if the point reached is a usable fit (converged, or stopped by a cap or a
        cancel); False when the seed had to be kept."""
        return self not in (Status.NON_FINITE, Status.FAILED)

    @property
    def stopped_early(self) -> bool:
        """True if stopped from outside the fit (time cap or cancel) before its end."""
        return self in (Status.TIME, Status.CANCELLED)
