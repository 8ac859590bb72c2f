"""The per-point function: the dynamics' residuals, the support rows and the reported outputs at one collocation
point, and its stacked form over all points."""
from __future__ import annotations


import casadi as ca
import numpy as np

from colloc_balance.problem import cost as cost_mod
from colloc_balance.dynamics.system import Dynamics
from colloc_balance.dynamics.state import ControlRows, StateRows
from colloc_balance.model.model import Model
from colloc_balance.dynamics import constraints as constraints_mod
from colloc_balance.dynamics import contact
from colloc_balance.problem.sections import Support


def support_rows(model: Model, dyn: Dynamics, support: Support, q, qd, qdd, plat, force) -> ca.SX:
    """Inequality rows (>= 0, scaled by body weight) of feet in place: CoP within heel-toe and
    Fy >= 0 always, the vertical-force band and the friction cone when the problem file asks
    (``force``: the platform reaction, N)."""
    weight = model.body_weight_N
    rows = [dyn.support(q, qd, qdd, plat[0], plat[1], plat[2])]
    if support.vertical_force_band_N is not None:
        rows.append(contact.vertical_force_band(force, weight, support.vertical_force_band_N))
    if support.friction_coefficient is not None:
        rows.append(contact.friction_margins(force, support.friction_coefficient))
    return ca.vertcat(*rows) / weight


def feet_support_rows(model: Model, dyn: Dynamics, support: Support, lam) -> ca.SX:
    """Inequality rows (>= 0, scaled by body weight) of a 3D model: each foot's CoP inside its sole and
    Fy >= 0; the band on the feet's total vertical force and each foot's friction pyramid when asked."""
    weight = model.body_weight_N
    rows = [dyn.foot_support(lam)]
    if support.vertical_force_band_N is not None:
        rows.append(contact.vertical_force_band(constraints_mod.total_force(model, lam), weight,
                                                support.vertical_force_band_N))
    if support.friction_coefficient is not None:
        rows.append(constraints_mod.friction_margins(model, lam, support.friction_coefficient))
    return ca.vertcat(*rows) / weight


def split_controls(model: Model, n_c: int, elastic: bool, u) -> tuple:
    """(dft_n or None, lambda (n_c), qdd) of a control column (``ControlRows``)."""
    r = ControlRows(model.n_q, model.n_muscles, n_c, elastic)
    return (u[r.dft] if elastic else None), u[r.lam], u[r.qdd]


def point_function(model: Model, dyn: Dynamics, elastic: bool, com0_x: float, support: Support = Support(),
                    effort_measure: str = "activation_squared") -> ca.Function:
    n_q, n_m, n_c = model.n_q, model.n_muscles, dyn.n_c
    r = StateRows.of(model, elastic)
    n_u = n_q + (n_m if elastic else 0) + n_c
    x, u, e, plat = ca.SX.sym("x", r.size), ca.SX.sym("u", n_u), ca.SX.sym("e", n_m), ca.SX.sym("plat", 3)
    q, qd, a = x[r.q], x[r.qd], x[r.a]
    xp, vp, ap = plat[0], plat[1], plat[2]
    l_mt, v_mt, _ = dyn.paths(q, qd)
    dft, lam, qdd = split_controls(model, n_c, elastic, u)
    if elastic:
        ft = x[r.ft]
        contraction = dyn.contraction(a, ft, dft, l_mt, v_mt)[0]
    else:
        ft = dyn.rigid_tendon_force(a, l_mt, v_mt)
        contraction = ca.SX.zeros(0)
    _, tau_need = dyn.inverse_dynamics(q, qd, qdd, xp, vp, ap)
    weight = model.body_weight_N
    tau_scale = weight * 0.1  # body weight x 10 cm (N m)
    residual = tau_need - dyn.muscle_moments(q, ft) - dyn.passive(q, qd)
    com_p, com_v, com_a = dyn.com(q, qd, qdd, xp, vp, ap)
    if model.is_3d:
        phi, jac = dyn.constraints(q)
        n_root = constraints_mod.root_foot_rows(model)  # a root foot's multipliers enter the balance rows only
        eq = ca.vertcat((residual - jac.T @ lam[n_root:]) / tau_scale, contraction,
                        dyn.constraint_acceleration(q, qd, qdd),
                        dyn.balance(q, qd, qdd, xp, vp, ap, lam) / weight if n_root else ca.SX.zeros(0))
        ineq = feet_support_rows(model, dyn, support, lam)
        axis = ca.DM(list(model.platform_axis))
        lateral = ca.cross(axis, ca.DM([0.0, 1.0, 0.0]))
        rel = com_p - axis * xp
        signals_x = ca.vertcat(ca.dot(rel, axis) - com0_x, ca.dot(com_v, axis) - vp, ca.dot(com_a, axis) - ap)
        total = constraints_mod.total_force(model, lam)
        cop = dyn.foot_cop(lam)
        extra = ca.vertcat(combined_cop_along(dyn, cop, axis), ca.dot(total, axis), total[1], ca.dot(rel, axis),
                           com_p[1], ca.dot(rel, lateral), dyn.hat_pitch_roll(q), cop, ca.mmax(ca.fabs(phi)))
    else:
        eq = ca.vertcat(residual / tau_scale, contraction)
        force, _, cop = dyn.reaction(q, qd, qdd, xp, vp, ap)
        ineq = support_rows(model, dyn, support, q, qd, qdd, plat, force)
        signals_x = ca.vertcat(com_p[0] - xp - com0_x, com_v[0] - vp, com_a[0] - ap)
        extra = ca.vertcat(cop, force[0], force[1], com_p[0] - xp, com_p[1])
    xdot = ca.vertcat(qd, qdd, dyn.activation_rate(e, a), dft if elastic else ca.SX.zeros(0))
    theta, omega = dyn.hat(q, qd)
    effort = cost_mod.effort_sum(a, effort_measure, dyn.muscle_copies * cost_mod.effort_weights(model, effort_measure))
    signals = ca.vertcat(100 * signals_x, theta, omega, effort)
    return ca.Function("point", [x, u, e, plat], [xdot, eq, ineq, signals, extra],
                       ["x", "u", "e", "plat"], ["xdot", "eq", "ineq", "signals", "extra"])


def combined_cop_along(dyn: Dynamics, cop, axis) -> ca.SX:
    """Centre of pressure of both feet together along the platform axis (m, from the platform origin)."""
    num = den = 0
    for k, plane in enumerate(dyn.sole_planes):
        su, sv, fy = cop[3 * k], cop[3 * k + 1], cop[3 * k + 2]
        point = ca.DM(plane.origin) + su * ca.DM(plane.u) + sv * ca.DM(plane.v)
        num, den = num + ca.dot(point, axis) * fy, den + fy
    return num / den


def stacked_point_function(point: ca.Function) -> ca.Function:
    """(z, plat) -> P: ``point`` with its inputs x, u, e stacked into z and its outputs xdot, eq,
    ineq, signals stacked into P (the form ``derivatives.structured_derivatives`` works on)."""
    sizes = [point.size1_in(i) for i in range(3)]
    z, plat = ca.SX.sym("z", sum(sizes)), ca.SX.sym("plat", 3)
    offs = np.cumsum([0] + sizes)
    outs = point(*[z[offs[i]:offs[i + 1]] for i in range(3)], plat)
    return ca.Function("point_stacked", [z, plat], [ca.vertcat(*outs[:4])], ["z", "plat"], ["P"])


EXTRA_NAMES = ("cop_x_m", "reaction_x_N", "reaction_y_N", "com_rel_platform_x_m", "com_y_m")


def extra_names(model: Model) -> tuple[str, ...]:
    """Names of the point function's ``extra`` outputs. 3D models: x means along the platform axis
    (the CoP of both feet, the feet's total horizontal force, the CoM relative to the platform), then
    the CoM's lateral offset, the HAT's forward lean and roll (rad), per foot its CoP along and across
    the sole (m) and its vertical force (N), and the largest feet-constraint residual (m | rad)."""
    if not model.is_3d:
        return EXTRA_NAMES
    feet = [n for f in model.feet for n in (f"{f.body}_cop_u_m", f"{f.body}_cop_v_m", f"{f.body}_fy_N")]
    return EXTRA_NAMES + ("com_lateral_m", "hat_pitch_rad", "hat_roll_rad", *feet, "constraint_residual")
