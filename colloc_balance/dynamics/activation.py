"""First-order activation dynamics with tanh-smoothed switching (De Groote et al. 2016)."""
from __future__ import annotations

import casadi as ca


def activation_derivative(e, a, tau_act_s: float = 0.015, tau_deact_s: float = 0.060, smoothing: float = 10.0):
    """da/dt (1/s) for excitation ``e`` and activation ``a`` (both 0..1).

    da/dt = [f / (tau_a (0.5 + 1.5 a)) + (0.5 + 1.5 a) (1 - f) / tau_d] (e - a),
    f = 0.5 tanh(b (e - a)) + 0.5, b = ``smoothing`` (10 by default).
    """
    f = 0.5 * ca.tanh(smoothing * (e - a)) + 0.5
    k = 0.5 + 1.5 * a
    return (f / (tau_act_s * k) + k * (1 - f) / tau_deact_s) * (e - a)
