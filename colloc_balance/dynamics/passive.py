"""Passive joint moments (ligaments and other soft tissue), one expression per coordinate."""
from __future__ import annotations

import casadi as ca

from colloc_balance.model.model import Model


def passive_moments(model: Model, q, qd):
    """Vector of passive generalised forces (N m), one per joint coordinate (0 where none is given).

    M = k1 exp(k2 (q - theta2)) + k3 exp(k4 (q - theta1)) - damping * qd
    """
    out = [0] * model.n_q
    index = {c: i for i, c in enumerate(model.coordinates)}
    for p in model.passive_moments:
        i = index[p.coordinate]
        out[i] = (p.k1_N_m * ca.exp(p.k2_per_rad * (q[i] - p.theta2_rad))
                  + p.k3_N_m * ca.exp(p.k4_per_rad * (q[i] - p.theta1_rad))
                  - p.damping_N_m_s_per_rad * qd[i])
    return ca.vertcat(*out)
