"""Replay of explicit dynamics under time-varying linear feedback to a reference (model-agnostic).

    e(t) = clip(e*(t) + K(t) (y*(t) - y(t)), e_min, e_max)

K(t) is linear in time between the grid points of the gains (0 before the grid starts, e.g.
during a neural delay). The replay is integrated by scipy's Radau IIA (order 5, variable step)
segment by segment between breakpoints (where e*(t) has kinks); the feedback correction
K (y* - y) is recorded at the integrator's *accepted* points only (its trial evaluations are not
the feedback that was applied), and at the report times through the dense output.
"""
from __future__ import annotations

from dataclasses import dataclass
from typing import Callable

import numpy as np

from colloc_balance.verify.integrate import radau_piece
from colloc_balance.verify.lqr import compose_steps, riccati_gains, zoh_discretise

Vector = np.ndarray


@dataclass
class Gains:
    """Feedback gains K (m x n) at the grid times (s), linear in between, 0 outside the grid."""

    grid_s: np.ndarray
    k: np.ndarray  # (len(grid_s), m, n)

    def at(self, t: float) -> np.ndarray:
        g = self.grid_s
        if t < g[0] or t > g[-1]:
            return np.zeros(self.k.shape[1:])
        i = int(np.clip(np.searchsorted(g, t, side="right") - 1, 0, len(g) - 2))
        s = (t - g[i]) / (g[i + 1] - g[i])
        return (1 - s) * self.k[i] + s * self.k[i + 1]


@dataclass
class Linearisation:
    a: np.ndarray   # (N+1, n, n) continuous A at the grid points
    ad: np.ndarray  # (N, n, n) discretisation of each step (``lqr.half_step_discretise``)
    bd: np.ndarray  # (N, n, m)
    h_s: np.ndarray  # (N,) step lengths


def discretise_along(grid_s: np.ndarray, a: np.ndarray, b: np.ndarray) -> Linearisation:
    """The steps of ``grid_s`` discretised from the continuous A (N+1 x n x n) and B (N+1 x n x m) at
    its points, each point's (A, B) held over the half-steps next to it (``lqr.half_step_discretise``).
    A point between two equal steps has equal half-steps on both sides: one matrix exponential serves both."""
    h = np.diff(grid_s)
    cache: dict = {}

    def half(i: int, length: float):
        key = (i, round(length, 15))
        if key not in cache:
            cache[key] = zoh_discretise(a[i], b[i], length)
        return cache[key]

    steps = [compose_steps(half(i, 0.5 * hi), half(i + 1, 0.5 * hi)) for i, hi in enumerate(h)]
    return Linearisation(a, np.array([s[0] for s in steps]), np.array([s[1] for s in steps]), h)


def lqr_gains(lin: Linearisation, grid_s: np.ndarray, q: np.ndarray, r: np.ndarray, q_final: np.ndarray) -> Gains:
    """Finite-horizon LQR gains on the grid of ``lin`` (see ``lqr.riccati_gains``)."""
    return Gains(grid_s.copy(), riccati_gains(lin.ad, lin.bd, lin.h_s, q, r, q_final))


@dataclass
class TrackingResult:
    success: bool
    message: str
    t_accepted: np.ndarray          # s, the integrator's accepted points
    y_accepted: np.ndarray          # n x k
    correction_accepted: np.ndarray  # m x k, K (y* - y) before clipping
    y_report: np.ndarray            # n x len(t_report) (nan after a failure)
    correction_report: np.ndarray   # m x len(t_report)
    n_rhs: int


def replay(f: Callable, jac_y: Callable, jac_e: Callable, y_ref: Callable, e_ref: Callable, gains: Gains,
           y0: Vector, breakpoints_s: np.ndarray, e_bounds: tuple[float, float], t_report: np.ndarray,
           rtol: float = 1e-8, atol: float = 1e-9, diverged: Callable[[Vector], bool] | None = None
           ) -> TrackingResult:
    """Integrate dy/dt = f(t, y, e(t, y)) under the feedback law above from ``y0``.

    ``f(t, y, e)``, ``jac_y(t, y, e)`` (n x n), ``jac_e(t, y, e)`` (n x m): the open-loop dynamics and
    their Jacobians; ``y_ref(t)``, ``e_ref(t)``: the reference; ``diverged(y)`` stops the replay."""
    lo, hi = e_bounds
    calls = [0]

    def control(t, y):
        k = gains.at(t)
        corr = k @ (y_ref(t) - y)
        return k, corr, np.clip(e_ref(t) + corr, lo, hi)

    def rhs(t, y):
        calls[0] += 1
        return f(t, y, control(t, y)[2])

    def jac(t, y):
        k, corr, e = control(t, y)
        j = jac_y(t, y, e)
        free = (e > lo) & (e < hi)  # where the clip is active the feedback has no effect
        if np.any(free):
            j = j - jac_e(t, y, e)[:, free] @ k[free]
        return j

    n = len(y0)
    m = len(e_ref(breakpoints_s[0]))
    y_rep = np.full((n, len(t_report)), np.nan)
    c_rep = np.full((m, len(t_report)), np.nan)
    t_acc, y_acc = [breakpoints_s[0]], [np.asarray(y0, float)]
    y = np.asarray(y0, float)
    ok, msg = True, "ok"
    for t_a, t_b in zip(breakpoints_s[:-1], breakpoints_s[1:]):
        res, failure = radau_piece(rhs, jac, (t_a, t_b), y, rtol, atol, t_report, y_rep)
        if failure:
            ok, msg = False, failure
            break
        t_acc.extend(res.t[1:]), y_acc.extend(res.y[:, 1:].T)
        y = res.y[:, -1]
        if diverged is not None and diverged(y):
            ok, msg = False, f"diverged at t = {t_b:.3f} s"
            break
    t_acc, y_acc = np.array(t_acc), np.array(y_acc).T
    corr_acc = np.column_stack([control(t, y_acc[:, j])[1] for j, t in enumerate(t_acc)])
    for j, t in enumerate(t_report):
        if np.all(np.isfinite(y_rep[:, j])):
            c_rep[:, j] = control(t, y_rep[:, j])[1]
    return TrackingResult(ok, msg, t_acc, y_acc, corr_acc, y_rep, c_rep, calls[0])


def time_weighted_rms(t: np.ndarray, values: np.ndarray) -> np.ndarray:
    """RMS over time of each row of ``values`` sampled at (irregular) times ``t`` (trapezoidal)."""
    if len(t) < 2 or t[-1] <= t[0]:
        return np.sqrt(np.mean(values ** 2, axis=1))
    return np.sqrt(np.trapezoid(values ** 2, t, axis=1) / (t[-1] - t[0]))
