"""The formulation section 6 cost, term by term, for CasADi expressions or numpy arrays alike.

    J = k_x S[x^2] + k_theta S[theta^2] + k_mu s_mu S[E(mu)]
        + S_terminal[k_xf x^2 + k_vf xdot^2 + k_af xddot^2 + k_thetaf theta^2 + k_omegaf omega^2]

E(mu) is the effort measure of the problem file (``effort.measure``, see ``effort_sum``):
sum_j mu_j^2 by default (the study's), sum_j mu_j^3, or sum_j w_j mu_j^2 with w_j the muscle
volume normalised so that sum_j w_j = number of muscles.

x in cm (CoM relative to the platform, minus its initial value), xdot in cm/s, xddot in
cm/s^2, theta in rad, omega in rad/s, mu activations. S[.] is the sum over samples every
1 ms, evaluated as (1 / 1 ms) * integral dt with the scheme's quadrature, so weights keep
their meaning on any mesh.
"""
from __future__ import annotations

import casadi as ca
import numpy as np

SAMPLE_PERIOD_S = 1e-3
#: Order of the weight parameter vector of the NLP.
PARAMETER_NAMES = ("k_x", "k_theta", "k_mu", "k_xf", "k_vf", "k_af", "k_thetaf", "k_omegaf", "s_mu")
TERM_NAMES = ("com", "trunk", "effort", "terminal_com", "terminal_com_vel", "terminal_com_acc", "terminal_trunk",
              "terminal_trunk_vel")
#: Sampled signals the cost needs, in this order (rows of the signal matrix).
SIGNALS = ("x_cm", "xdot_cm_s", "xddot_cm_s2", "theta_rad", "omega_rad_s", "effort_sum")


def effort_weights(model, measure: str) -> np.ndarray:
    """Per-muscle weights w_j (-) of the effort measure: 1 for the unweighted measures; for
    ``volume_weighted_activation_squared`` the muscle volume (proportional to max isometric force
    x optimal fibre length, as specific tension is common to all muscles) normalised so that the
    weights sum to the muscle count (then E(mu) equals sum mu^2 when every activation is equal)."""
    n_m = model.n_muscles
    if measure != "volume_weighted_activation_squared":
        return np.ones(n_m)
    vol = np.array([m.max_isometric_force_N * m.optimal_fiber_length_m for m in model.muscles])
    return vol * n_m / vol.sum()


def effort_sum(activations, measure: str, weights: np.ndarray):
    """E(mu) of one sample: ``activations`` a column (CasADi) or an n_m x n array (numpy, one value
    per column). Activations are positive (bounded below by a > 0), so mu^3 needs no absolute value."""
    power = 3 if measure == "activation_cubed" else 2
    if isinstance(activations, (ca.MX, ca.SX, ca.DM)):
        return ca.dot(ca.DM(weights), activations ** power)
    return np.asarray(weights) @ (np.asarray(activations) ** power)


def _quad(values, weights):
    """sum_i weights_i * values_i for a CasADi row or a numpy vector."""
    if isinstance(values, (ca.MX, ca.SX, ca.DM)):
        return ca.mtimes(values, ca.DM(weights))
    return float(np.asarray(values) @ np.asarray(weights))


def cost_terms(signals, quad_window_s: np.ndarray, quad_terminal_s: np.ndarray, params) -> dict:
    """Each term of J. ``signals``: mapping SIGNALS -> samples at the collocation points;
    ``quad_window_s``/``quad_terminal_s``: quadrature weights (s) over the window and the terminal window;
    ``params``: mapping or sequence in PARAMETER_NAMES order."""
    p = params if isinstance(params, dict) else dict(zip(PARAMETER_NAMES, [params[i] for i in range(9)]))
    per_sample = 1.0 / SAMPLE_PERIOD_S
    s = signals
    return {
        "com": p["k_x"] * per_sample * _quad(s["x_cm"] ** 2, quad_window_s),
        "trunk": p["k_theta"] * per_sample * _quad(s["theta_rad"] ** 2, quad_window_s),
        "effort": p["k_mu"] * p["s_mu"] * per_sample * _quad(s["effort_sum"], quad_window_s),
        "terminal_com": p["k_xf"] * per_sample * _quad(s["x_cm"] ** 2, quad_terminal_s),
        "terminal_com_vel": p["k_vf"] * per_sample * _quad(s["xdot_cm_s"] ** 2, quad_terminal_s),
        "terminal_com_acc": p["k_af"] * per_sample * _quad(s["xddot_cm_s2"] ** 2, quad_terminal_s),
        "terminal_trunk": p["k_thetaf"] * per_sample * _quad(s["theta_rad"] ** 2, quad_terminal_s),
        "terminal_trunk_vel": p["k_omegaf"] * per_sample * _quad(s["omega_rad_s"] ** 2, quad_terminal_s),
    }


def parameter_vector(weights: dict, terminal: dict, effort_scale: float) -> np.ndarray:
    merged = {**weights, **terminal, "s_mu": effort_scale}
    return np.array([merged[k] for k in PARAMETER_NAMES], float)
