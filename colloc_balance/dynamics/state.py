"""The rows of a state column, y = [q, qd, a, ft]: joint coordinates (rad; m for translations), their speeds
(rad/s, m/s), muscle activations (-) and, with elastic tendons, normalised tendon forces (-). Every module
that slices a state column takes its rows from here."""
from __future__ import annotations

from dataclasses import dataclass


@dataclass(frozen=True)
class StateRows:
    """Row slices of a state column of a model with ``n_q`` coordinates and ``n_m`` muscles."""

    n_q: int
    n_m: int
    elastic: bool = True

    @classmethod
    def of(cls, model, elastic: bool = True) -> "StateRows":
        return cls(model.n_q, model.n_muscles, elastic)

    @property
    def q(self) -> slice:
        return slice(0, self.n_q)

    @property
    def qd(self) -> slice:
        return slice(self.n_q, 2 * self.n_q)

    @property
    def a(self) -> slice:
        return slice(2 * self.n_q, 2 * self.n_q + self.n_m)

    @property
    def ft(self) -> slice:
        """Tendon forces (an empty slice with rigid tendons)."""
        start = 2 * self.n_q + self.n_m
        return slice(start, start + (self.n_m if self.elastic else 0))

    @property
    def size(self) -> int:
        return 2 * self.n_q + self.n_m * (2 if self.elastic else 1)
