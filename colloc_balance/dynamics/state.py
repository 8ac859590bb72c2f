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
        return self.ft.stop


@dataclass(frozen=True)
class ControlRows:
    """Row slices of a control column, u = [dft, lambda, qdd]: the normalised tendon forces' rates (1/s, elastic
    tendons only), the feet constraints' multipliers (N, N m; 3D models only) and the joint accelerations (rad/s^2;
    m/s^2 for translations)."""

    n_q: int
    n_m: int
    n_c: int = 0
    elastic: bool = True

    @property
    def dft(self) -> slice:
        return slice(0, self.n_m if self.elastic else 0)

    @property
    def lam(self) -> slice:
        start = self.dft.stop
        return slice(start, start + self.n_c)

    @property
    def qdd(self) -> slice:
        start = self.lam.stop
        return slice(start, start + self.n_q)

    @property
    def size(self) -> int:
        return self.qdd.stop
