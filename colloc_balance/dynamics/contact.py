"""Feet-in-place support: centre of pressure and the support constraints (formulation section 3)."""
from __future__ import annotations

import casadi as ca

from colloc_balance.model.schema import Model


def center_of_pressure_x(model: Model, force, moment_about_root):
    """CoP on the sole line, x relative to the root origin (m, forward +).

    The platform's force (Fx, Fy) and moment Mz about the root origin are equivalent to the
    force alone acting at (x_cop, sole_y): Mz = x_cop Fy - sole_y Fx.
    """
    y_s = model.contact.sole_y_m
    return (moment_about_root[2] + y_s * force[0]) / force[1]


def support_margins(model: Model, force, moment_about_root):
    """Constraints that are >= 0 when the CoP is between heel and toe and the vertical force >= 0.

    Written without division: (Mz + ys Fx) - heel Fy >= 0, toe Fy - (Mz + ys Fx) >= 0, Fy >= 0 (N, N m).
    """
    c = model.contact
    lever = moment_about_root[2] + c.sole_y_m * force[0]
    return ca.vertcat(lever - c.heel_x_m * force[1], c.toe_x_m * force[1] - lever, force[1])


def vertical_force_band(force, body_weight_N: float, band_N: float):
    """>= 0 when the vertical reaction stays within +-``band_N`` of body weight (N):
    Fy - (W - band) >= 0 and (W + band) - Fy >= 0 (formulation section 8, feet in place)."""
    return ca.vertcat(force[1] - (body_weight_N - band_N), (body_weight_N + band_N) - force[1])


def friction_margins(force, friction_coefficient: float):
    """>= 0 when the horizontal reaction is inside the friction cone: mu Fy - Fx >= 0 and mu Fy + Fx >= 0 (N)."""
    return ca.vertcat(friction_coefficient * force[1] - force[0], friction_coefficient * force[1] + force[0])
