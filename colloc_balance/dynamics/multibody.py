"""Symbolic multibody dynamics of a kinematic tree on a translating platform (CasADi SX).

General tree code: forward kinematics composes 3x3 rotations and offsets joint by
joint (root first), and inverse dynamics projects every body's Newton-Euler
equations on the generalised speeds (Kane's method):

    tau = sum_i  Jv_i^T m_i (a_i - g)  +  Jw_i^T (I_i alpha_i + w_i x I_i w_i)

with Jv_i = d v_i / d Qdot and Jw_i = d w_i / d Qdot obtained by AD. Q = [x_p, q]
stacks the platform displacement (m, along ``platform_axis``) in front of the joint
coordinates (rad). The platform entry of tau is the force the platform must exert
along its axis (N); the joint entries are the joint moments needed (N m).

Revolute and slider joints; multi-coordinate joints are chains of them through massless
frames. Kinematic constraints (feet held on the platform) are in ``constraints``: their
multipliers enter the same residual as J^T lambda.
"""
from __future__ import annotations

from dataclasses import dataclass

import casadi as ca

from colloc_balance.model.model import Joint, Model


def rotation_about(axis, angle) -> ca.SX:
    """Rotation matrix (3x3) by ``angle`` (rad) about the unit ``axis`` (Rodrigues)."""
    k = ca.SX(list(axis))
    kx = ca.skew(k)
    return ca.SX.eye(3) + ca.sin(angle) * kx + (1 - ca.cos(angle)) * (kx @ kx)


def joint_transform(joint: Joint, q) -> tuple[ca.SX, ca.SX]:
    """(R, r): child orientation in the parent and child origin in the parent frame (m)."""
    if joint.type == "slider":
        r = ca.SX(list(joint.parent_offset_m)) + ca.SX(list(joint.axis)) * q - ca.SX(list(joint.child_offset_m))
        return ca.SX.eye(3), r
    if joint.type != "revolute":  # pragma: no cover - the schema rejects other types
        raise NotImplementedError(joint.type)
    rot = rotation_about(joint.axis, q)
    trans = ca.SX.zeros(3)
    if joint.translation_m is not None:
        trans = ca.vertcat(*[p(q) for p in joint.translation_m])  # Polynomial1D works on SX
    r = ca.SX(list(joint.parent_offset_m)) + trans - rot @ ca.SX(list(joint.child_offset_m))
    return rot, r


def inertia_matrix(body) -> ca.SX:
    ixx, iyy, izz, ixy, ixz, iyz = body.inertia_kg_m2
    return ca.SX([[ixx, ixy, ixz], [ixy, iyy, iyz], [ixz, iyz, izz]])


@dataclass
class TreeSymbols:
    """Symbols and expressions of the tree; all vectors in ground axes (m, m/s, m/s^2, rad/s)."""

    q: ca.SX
    qd: ca.SX
    qdd: ca.SX
    xp: ca.SX
    vp: ca.SX
    ap: ca.SX
    rotations: dict
    origins: dict
    coms: dict
    omegas: dict


def forward_kinematics(model: Model, q, qd, xp) -> tuple[dict, dict, dict, dict]:
    """Body rotations, origins, CoMs (ground) and angular velocities, keyed by body name."""
    axis = ca.SX(list(model.platform_axis))
    r0 = ca.SX.eye(3) if model.root_rotation is None else ca.reshape(ca.SX(list(model.root_rotation)), 3, 3).T
    rot = {model.root: r0}
    org = {model.root: axis * xp + ca.SX(list(model.root_offset_m))}
    omega = {model.root: ca.SX.zeros(3)}
    for i, j in enumerate(model.joints):
        r_rel, p_rel = joint_transform(j, q[i])
        spin = ca.SX(list(j.axis)) * qd[i] if j.type == "revolute" else ca.SX.zeros(3)
        if j.reversed:  # the child is placed: the parent from the inverse transform (the spin axis is the same in both)
            rp = rot[j.child] @ r_rel.T
            rot[j.parent] = rp
            org[j.parent] = org[j.child] - rp @ p_rel
            omega[j.parent] = omega[j.child] - rp @ spin
            continue
        rp = rot[j.parent]
        rot[j.child] = rp @ r_rel
        org[j.child] = org[j.parent] + rp @ p_rel
        omega[j.child] = omega[j.parent] + rp @ spin
    coms = {b.name: org[b.name] + rot[b.name] @ ca.SX(list(b.com_m)) for b in model.bodies}
    return rot, org, coms, omega


def tree_symbols(model: Model) -> TreeSymbols:
    n = model.n_q
    q, qd, qdd = ca.SX.sym("q", n), ca.SX.sym("qd", n), ca.SX.sym("qdd", n)
    xp, vp, ap = ca.SX.sym("xp"), ca.SX.sym("vp"), ca.SX.sym("ap")
    rot, org, coms, omega = forward_kinematics(model, q, qd, xp)
    return TreeSymbols(q, qd, qdd, xp, vp, ap, rot, org, coms, omega)


def _time_derivative(expr, s: TreeSymbols, order_inputs):
    """d/dt of expr(Q, Qdot): dexpr/dQ Qdot + dexpr/dQdot Qddot."""
    big_q, big_qd, big_qdd = order_inputs
    return ca.jacobian(expr, big_q) @ big_qd + ca.jacobian(expr, big_qd) @ big_qdd


def newton_euler_terms(model: Model, s: TreeSymbols):
    """Per body: (Jv, Jw, F = m (a - g), M = I alpha + w x I w, com), in ground axes."""
    big_q = ca.vertcat(s.xp, s.q)
    big_qd = ca.vertcat(s.vp, s.qd)
    big_qdd = ca.vertcat(s.ap, s.qdd)
    g = ca.SX(list(model.gravity_m_s2))
    out = []
    for b in model.bodies:
        c = s.coms[b.name]
        v = ca.jacobian(c, big_q) @ big_qd
        a = _time_derivative(v, s, (big_q, big_qd, big_qdd))
        w = s.omegas[b.name]
        alpha = _time_derivative(w, s, (big_q, big_qd, big_qdd))
        r = s.rotations[b.name]
        i_g = r @ inertia_matrix(b) @ r.T
        force = b.mass_kg * (a - g)
        moment = i_g @ alpha + ca.cross(w, i_g @ w)
        out.append((ca.jacobian(v, big_qd), ca.jacobian(w, big_qd), force, moment, c))
    return out


def generalized_forces(model: Model, s: TreeSymbols) -> ca.SX:
    """[platform force along its axis (N); joint moments (N m)] needed for the given motion."""
    tau = ca.SX.zeros(model.n_q + 1)
    for jv, jw, force, moment, _ in newton_euler_terms(model, s):
        tau += jv.T @ force + jw.T @ moment
    return tau


def platform_reaction(model: Model, s: TreeSymbols) -> tuple[ca.SX, ca.SX]:
    """Force (N, ground axes) and moment about the root origin (N m) exerted by the platform."""
    a_pt = s.origins[model.root]
    force = ca.SX.zeros(3)
    moment = ca.SX.zeros(3)
    for _, _, f, m, c in newton_euler_terms(model, s):
        force += f
        moment += ca.cross(c - a_pt, f) + m
    return force, moment


def center_of_mass(model: Model, s: TreeSymbols) -> ca.SX:
    total = model.total_mass_kg
    return sum((b.mass_kg * s.coms[b.name] for b in model.bodies), ca.SX.zeros(3)) / total


def hat_angle(model: Model, s: TreeSymbols) -> ca.SX:
    """HAT angle from vertical (rad, forward +): rotation of the HAT frame about z (sagittal models);
    for 3D models the lean of the HAT's up axis toward the platform axis (``hat_lean``)."""
    r = s.rotations[model.hat_body]
    if model.is_3d:
        return hat_lean(r, model.platform_axis)
    return model.hat_forward_sign * ca.atan2(r[1, 0], r[0, 0])


def hat_lean(rotation, direction) -> ca.SX:
    """Lean (rad) of a frame's up (y) axis from vertical toward the horizontal unit ``direction``:
    atan2(b . direction, b_y), b = rotation[:, 1]. Toward +x: forward lean; toward +z: to the right."""
    b = rotation[:, 1]
    d = ca.SX(list(direction))
    return ca.atan2(ca.dot(b, d), b[1])


def kinetic_energy(model: Model, s: TreeSymbols) -> ca.SX:
    big_q = ca.vertcat(s.xp, s.q)
    big_qd = ca.vertcat(s.vp, s.qd)
    ke = 0
    for b in model.bodies:
        v = ca.jacobian(s.coms[b.name], big_q) @ big_qd
        w = s.omegas[b.name]
        r = s.rotations[b.name]
        ke += 0.5 * b.mass_kg * ca.dot(v, v) + 0.5 * ca.dot(w, r @ inertia_matrix(b) @ r.T @ w)
    return ke


def potential_energy(model: Model, s: TreeSymbols) -> ca.SX:
    g = ca.SX(list(model.gravity_m_s2))
    return -sum(b.mass_kg * ca.dot(g, s.coms[b.name]) for b in model.bodies)
