"""Feet held on the platform (3D models): kinematic constraints, their reactions and the support.

Each foot's body is welded to the platform at its pose in the model's default posture q0,
and the foot's locked coordinates (the mtp) keep their default values. Position-level
constraints, all relative to the platform frame (so they do not depend on its motion):

    phi_foot = [ p(q) - p0 ;  vee(skew part of R(q) R0^T) ;  q_lock - q_lock0 ]   (m, -, rad)

p: the body origin relative to the platform origin (m), R: its orientation. At phi = 0 the
rows' Jacobian J = d phi / dq equals [linear velocity Jacobian; angular velocity Jacobian;
selector], so the constraint multipliers lambda in

    M(q) qdd + bias(q, qd, platform) = muscle + passive moments + J(q)^T lambda

are the platform's force on the foot at its body origin (N, ground axes), its moment (N m,
ground axes) and the lock's joint moment (N m). The centre of pressure and the support
conditions follow from that wrench on the horizontal sole plane of each foot.

Both the collocation and the forward simulation impose the constraints at acceleration level
with Baumgarte stabilisation,

    J qdd + dJ/dt qd + 2 b J qd + b^2 phi = 0,     b = BAUMGARTE_RATE,

so phi obeys phi'' + 2 b phi' + b^2 phi = 0 from phi(0) = phi'(0) = 0 (the standing start):
any drift the discretisation introduces decays at the rate b instead of accumulating. This
is one row per constraint and point (no over-determination, unlike position, velocity and
acceleration rows together), and the multipliers come out smooth (position-level rows alone
let them alternate between nodes and midpoints).
"""
from __future__ import annotations

from dataclasses import dataclass

import casadi as ca
import numpy as np

from colloc_balance.model.model import Foot, Model


#: Baumgarte rate (1/s) of the stabilised constraint (critically damped): faster than the body's own
#: motion (growth rates of a few per second to ~30 /s), slow against the muscles' stiffest states.
BAUMGARTE_RATE = 20.0


#: Rows per foot: 3 position, 3 orientation, then one per locked coordinate.
def rows_of(foot: Foot) -> int:
    return 6 + len(foot.locked_coordinates)


def n_constraints(model: Model) -> int:
    """Multipliers of every foot (a root foot's too: the platform's wrench on it)."""
    return sum(rows_of(f) for f in model.feet)


def root_foot_rows(model: Model) -> int:
    """Multipliers of a foot that is the root of the tree (0 or 6), the first ones: it has no constraint rows."""
    return 6 if model.feet and model.feet[0].body == model.root else 0


def balance(model: Model, s, lam) -> ca.SX:
    """A tree rooted at a foot: the whole body's Newton-Euler balance, the wrench its motion needs (force, N, and
    moment about the root origin, N m; ``multibody.platform_reaction``) minus the feet's (``foot_wrenches``), 6 rows."""
    from colloc_balance.dynamics.multibody import platform_reaction

    force, moment = platform_reaction(model, s)
    o_root = s.origins[model.root]
    for f, (fo, mo) in zip(model.feet, foot_wrenches(model, lam)):
        force = force - fo
        moment = moment - mo - ca.cross(s.origins[f.body] - o_root, fo)
    return ca.vertcat(force, moment)


def multiplier_names(model: Model) -> list[str]:
    out = []
    for f in model.feet:
        out += [f"{f.body}_force_{a}" for a in "xyz"] + [f"{f.body}_moment_{a}" for a in "xyz"]
        out += [f"{c}_lock_moment" for c in f.locked_coordinates]
    return out


def _vee_skew(m) -> ca.SX:
    """vee of the skew-symmetric part of a 3x3 matrix: (m - m^T) / 2 -> axial vector."""
    return 0.5 * ca.vertcat(m[2, 1] - m[1, 2], m[0, 2] - m[2, 0], m[1, 0] - m[0, 1])


def position_constraints(model: Model, q, rotations: dict, origins: dict, xp, targets: "FootTargets") -> ca.SX:
    """phi(q) (m, -, rad) of every foot, stacked in model.feet order."""
    axis = ca.SX(list(model.platform_axis))
    index = {c: i for i, c in enumerate(model.coordinates)}
    rows = []
    for f, (p0, r0) in zip(model.feet, targets.poses):
        if f.body == model.root:  # held by construction
            continue
        p = origins[f.body] - axis * xp - ca.SX(list(model.root_offset_m))
        rows.append(p - ca.DM(p0))
        rows.append(_vee_skew(rotations[f.body] @ ca.DM(r0).T))
        for c in f.locked_coordinates:
            rows.append(q[index[c]] - targets.locked[c])
    return ca.vertcat(*rows)


@dataclass(frozen=True)
class FootTargets:
    """Every foot's body pose at the default posture (relative to the platform) and the locked values."""

    poses: tuple  # per foot: (origin p0 (3,) m, rotation R0 (3, 3))
    locked: dict  # coordinate -> value (rad)


@dataclass(frozen=True)
class SolePlane:
    """A foot's sole in ground axes at its held pose: origin P (m), horizontal unit axes u (heel -> toe)
    and v (medial -> lateral sense of the model's z), the height of the plane (m), the limits (m)."""

    origin: np.ndarray
    u: np.ndarray
    v: np.ndarray
    plane_y_m: float
    heel_m: float
    toe_m: float
    v_min_m: float
    v_max_m: float


def sole_planes(model: Model, targets: FootTargets) -> list[SolePlane]:
    out = []
    for f, (p0, r0) in zip(model.feet, targets.poses):
        r0 = np.asarray(r0)
        u = r0[:, 0].copy()
        u[1] = 0.0
        u /= np.linalg.norm(u)
        v = r0[:, 2].copy()
        v[1] = 0.0
        v -= (v @ u) * u
        v /= np.linalg.norm(v)
        sole_point = np.asarray(p0) + r0 @ np.array([0.0, f.sole_y_m, 0.0])
        out.append(SolePlane(np.asarray(p0), u, v, float(sole_point[1]), f.heel_x_m, f.toe_x_m,
                             min(f.medial_z_m, f.lateral_z_m), max(f.medial_z_m, f.lateral_z_m)))
    return out


def foot_wrenches(model: Model, lam) -> list[tuple]:
    """Per foot (force (3) N, moment about the body origin (3) N m), ground axes, from the multipliers."""
    out, k = [], 0
    for f in model.feet:
        out.append((lam[k:k + 3], lam[k + 3:k + 6]))
        k += rows_of(f)
    return out


def cop_levers(plane: SolePlane, force, moment) -> tuple:
    """(s_u Fy, s_v Fy): the CoP's coordinates on the sole (m, along u and v from the body origin's
    projection) times the vertical force, written without division (N m)."""
    ry = plane.plane_y_m - plane.origin[1]
    lever_x = moment[2] + ry * force[0]    # = r_x Fy
    lever_z = ry * force[2] - moment[0]    # = r_z Fy
    su = plane.u[0] * lever_x + plane.u[2] * lever_z
    sv = plane.v[0] * lever_x + plane.v[2] * lever_z
    return su, sv


def support_margins(model: Model, planes: list[SolePlane], lam) -> ca.SX:
    """Per foot, >= 0 when its CoP is inside the sole rectangle and its vertical force >= 0 (N m, N):
    s_u Fy - heel Fy, toe Fy - s_u Fy, s_v Fy - v_min Fy, v_max Fy - s_v Fy, Fy."""
    rows = []
    for plane, (force, moment) in zip(planes, foot_wrenches(model, lam)):
        su, sv = cop_levers(plane, force, moment)
        fy = force[1]
        rows += [su - plane.heel_m * fy, plane.toe_m * fy - su, sv - plane.v_min_m * fy, plane.v_max_m * fy - sv, fy]
    return ca.vertcat(*rows)


def centers_of_pressure(model: Model, planes: list[SolePlane], lam) -> ca.SX:
    """Per foot: CoP along u and v from the body origin's projection (m), and Fy (N)."""
    rows = []
    for plane, (force, moment) in zip(planes, foot_wrenches(model, lam)):
        su, sv = cop_levers(plane, force, moment)
        rows += [su / force[1], sv / force[1], force[1]]
    return ca.vertcat(*rows)


def friction_margins(model: Model, lam, mu: float) -> ca.SX:
    """Per foot, the friction pyramid mu Fy +- Fx >= 0, mu Fy +- Fz >= 0 (N)."""
    rows = []
    for force, _ in foot_wrenches(model, lam):
        rows += [mu * force[1] - force[0], mu * force[1] + force[0], mu * force[1] - force[2], mu * force[1] + force[2]]
    return ca.vertcat(*rows)


def total_force(model: Model, lam) -> ca.SX:
    """Sum of the feet's forces (N, ground axes)."""
    return sum((f for f, _ in foot_wrenches(model, lam)), ca.SX.zeros(3))
