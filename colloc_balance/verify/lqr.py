"""Finite-horizon, discrete-time LQR along a reference trajectory (numpy/scipy only).

The continuous linearisation dy/dt = A(t) dy + B(t) du is known at the grid points (where the
reference satisfies the dynamics; between them an interpolated state can sit far off the slow
manifold of stiff muscle states, where the explicit dynamics are meaningless). Each point's
(A, B) is held over the half-steps next to it, and every step is discretised exactly under a
zero-order hold of du (matrix exponentials of [[A, B], [0, 0]] h/2), so stiff modes (tendon and
activation dynamics, time constants down to ~10 us) need no small steps. The Riccati recursion
then runs backward on the grid:

    K_i = (R_d + Bd_i' P_{i+1} Bd_i)^-1 Bd_i' P_{i+1} Ad_i
    P_i = Q_d + Ad_i' P_{i+1} (Ad_i - Bd_i K_i),      P_N = Q_f

with Q_d = Q h_i and R_d = R h_i (the continuous cost integral sampled on the grid), and the
feedback du_i = -K_i dy_i.
"""
from __future__ import annotations

import numpy as np
from scipy.linalg import expm


def zoh_discretise(a: np.ndarray, b: np.ndarray, h_s: float) -> tuple[np.ndarray, np.ndarray]:
    """(Ad, Bd) of dy/dt = A y + B u with u held constant over a step of ``h_s`` seconds."""
    n, m = b.shape
    aug = np.zeros((n + m, n + m))
    aug[:n, :n], aug[:n, n:] = a, b
    e = expm(aug * h_s)
    return e[:n, :n], e[:n, n:]


def compose_steps(first: tuple[np.ndarray, np.ndarray], second: tuple[np.ndarray, np.ndarray]
                  ) -> tuple[np.ndarray, np.ndarray]:
    """(Ad, Bd) of two zero-order-hold steps taken one after the other with the same held input."""
    (ad0, bd0), (ad1, bd1) = first, second
    return ad1 @ ad0, ad1 @ bd0 + bd1


def half_step_discretise(a0: np.ndarray, b0: np.ndarray, a1: np.ndarray, b1: np.ndarray,
                         h_s: float) -> tuple[np.ndarray, np.ndarray]:
    """(Ad, Bd) over a step of ``h_s`` with (A0, B0) for its first half and (A1, B1) for its second."""
    return compose_steps(zoh_discretise(a0, b0, 0.5 * h_s), zoh_discretise(a1, b1, 0.5 * h_s))


def riccati_gains(ad: np.ndarray, bd: np.ndarray, h_s: np.ndarray, q: np.ndarray, r: np.ndarray,
                  q_final: np.ndarray) -> np.ndarray:
    """Gains K (N+1 x m x n) of the finite-horizon discrete LQR on a grid of N steps.

    ``ad`` (N x n x n), ``bd`` (N x n x m): the discretised dynamics of each step; ``h_s`` (N,) the
    step lengths (s); ``q`` (n x n), ``r`` (m x m): continuous state and input weights per second;
    ``q_final`` (n x n) the terminal weight. No step follows the grid end: its gain repeats the last
    step's, so a gain interpolated in time stays continuous up to the end."""
    n_steps, n, m = bd.shape
    p = q_final.copy()
    gains = np.zeros((n_steps + 1, m, n))
    for i in range(n_steps - 1, -1, -1):
        a, b = ad[i], bd[i]
        pb = p @ b
        gains[i] = np.linalg.solve(r * h_s[i] + b.T @ pb, pb.T @ a)
        p = q * h_s[i] + a.T @ p @ (a - b @ gains[i])
        p = 0.5 * (p + p.T)  # keep it symmetric against round-off
    gains[-1] = gains[-2]
    return gains


def growth_rates(a: np.ndarray, ad: np.ndarray, span_s: float) -> tuple[float, float]:
    """(largest real part of the eigenvalues of A at the grid points (1/s), average growth rate
    ln(sigma_max(Ad_N ... Ad_1)) / span (1/s) of the open-loop transition matrix)."""
    largest = float(max(np.max(np.linalg.eigvals(ai).real) for ai in a))
    phi = np.eye(ad.shape[1])
    log_scale = 0.0
    for adi in ad:  # renormalise as we go: the product grows like e^(rate t)
        phi = adi @ phi
        s = np.linalg.norm(phi, 2)
        log_scale += np.log(s)
        phi /= s
    return largest, float((log_scale + np.log(np.linalg.norm(phi, 2))) / span_s)
