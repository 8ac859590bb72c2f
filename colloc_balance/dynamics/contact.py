"""Feet-in-place support: centre of pressure and the support constraints (formulation section 3)."""
from __future__ import annotations

import casadi as ca
import numpy as np

from colloc_balance.model.model import Model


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


def support_interval_m(model: Model, sole_planes=None) -> tuple[float, float]:
    """(rear, front): the base of support along the platform's axis of motion (m, relative to the
    platform origin, which the feet do not leave).

    2D: the sole line from heel to toe of the root body at its offset. 3D: the extent along the axis of
    every corner of every foot's sole rectangle at its held pose (``sole_planes``, from
    ``Dynamics.sole_planes``): the projection of their convex hull.
    """
    axis = np.asarray(model.platform_axis, float)
    if model.is_3d:
        if not sole_planes:
            raise ValueError("a 3D model's base of support needs its sole planes (Dynamics.sole_planes)")
        along = [float((p.origin + p.u * x + p.v * z) @ axis) for p in sole_planes
                 for x in (p.heel_m, p.toe_m) for z in (p.v_min_m, p.v_max_m)]
        return min(along), max(along)
    c = model.contact
    along = [float(_on_platform_m(model, x, c.sole_y_m) @ axis) for x in (c.heel_x_m, c.toe_x_m)]
    return min(along), max(along)


def sole_height_m(model: Model, sole_planes=None) -> float:
    """Height of the sole above the platform origin (m): the root's sole line (2D), the feet's mean (3D,
    ``Dynamics.sole_planes``)."""
    if model.is_3d:
        return float(np.mean([p.plane_y_m for p in sole_planes]))
    return float(_on_platform_m(model, 0.0, model.contact.sole_y_m)[1])


def _on_platform_m(model: Model, x_m: float, y_m: float) -> np.ndarray:
    """A point (x, y, 0) of the 2D root body's frame in the platform frame at its origin (m)."""
    rot = np.eye(3) if model.root_rotation is None else np.asarray(model.root_rotation, float).reshape(3, 3)
    return np.asarray(model.root_offset_m, float) + rot @ np.array([x_m, y_m, 0.0])
