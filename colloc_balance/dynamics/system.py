"""All symbolic dynamics of one model, as CasADi SX Functions (expandable, code-generatable).

``build_dynamics(model)`` returns a ``Dynamics`` bundle whose Functions take column
vectors; every name below states its inputs and outputs with units.
"""
from __future__ import annotations

from dataclasses import dataclass

import casadi as ca
import numpy as np

from colloc_balance.model.model import Model
from colloc_balance.dynamics import activation, constraints, contact, multibody, muscle, passive


@dataclass
class Dynamics:
    """CasADi Functions of a model (SI units).

    inverse_dynamics(q, qd, qdd, xp, vp, ap) -> (platform_force_N, joint_moments_N_m)
    reaction(q, qd, qdd, xp, vp, ap) -> (force_N[3], moment_about_ankle_N_m[3], cop_x_m)
    support(q, qd, qdd, xp, vp, ap) -> margins (>= 0 when feet stay flat), see contact.support_margins
    com(q, qd, qdd, xp, vp, ap) -> (position_m[3], velocity_m_s[3], acceleration_m_s2[3])
    hat(q, qd) -> (theta_rad, omega_rad_s)            HAT angle from vertical, forward +
    paths(q, qd) -> (l_mt_m[n_m], v_mt_m_s[n_m], moment_arms_m[n_q x n_m])
    contraction(a, ft_n, dft_n, l_mt, v_mt) -> (residual[n_m], lm_n[n_m], vm_n[n_m])
    tendon_force_rate(a, ft_n, l_mt, v_mt) -> dft_n_per_s[n_m]   (explicit form)
    rigid_tendon_force(a, l_mt, v_mt) -> ft_n[n_m]
    muscle_moments(q, ft_n) -> joint moments (N m) from tendon forces
    passive(q, qd) -> passive joint moments (N m)
    activation_rate(e, a) -> da/dt (1/s)
    energy(q, qd, xp, vp) -> (kinetic_J, potential_J)
    origins(q, xp) -> body-frame origins in ground (m), 3 x n_bodies in model order

    3D models (feet held on the platform, ``constraints`` module) have no ``reaction``/``support``
    of one support body (None) and instead:
    constraints(q) -> (phi[n_c], J[n_c x n_q])       position-level feet constraints and their Jacobian
    constraint_bias(q, qd) -> dJ/dt qd [n_c]
    constraint_acceleration(q, qd, qdd) -> J qdd + dJ/dt qd + 2 b J qd + b^2 phi [n_c] (Baumgarte, = 0)
    foot_support(lam) -> margins (>= 0: each CoP inside its sole, each Fy >= 0)
    foot_cop(lam) -> per foot (CoP along the sole's u, v (m), Fy (N))
    hat_pitch_roll(q) -> (forward lean, lean to the right) of the HAT (rad)
    """

    model: Model
    inverse_dynamics: ca.Function
    reaction: ca.Function
    support: ca.Function
    com: ca.Function
    hat: ca.Function
    paths: ca.Function
    contraction: ca.Function
    tendon_force_rate: ca.Function
    rigid_tendon_force: ca.Function
    muscle_moments: ca.Function
    passive: ca.Function
    activation_rate: ca.Function
    energy: ca.Function
    origins: ca.Function
    max_forces_N: ca.DM
    constraints: ca.Function | None = None
    constraint_bias: ca.Function | None = None
    constraint_acceleration: ca.Function | None = None
    foot_support: ca.Function | None = None
    foot_cop: ca.Function | None = None
    hat_pitch_roll: ca.Function | None = None
    sole_planes: list | None = None
    #: a tree rooted at a foot: (q, qd, qdd, xp, vp, ap, lam) -> the whole body's balance, 6 rows (N, N m; = 0)
    balance: ca.Function | None = None
    #: muscles each muscle stands for in the effort: 2 in the symmetric half model (``dynamics.symmetry``)
    muscle_copies: int = 1

    @property
    def n_c(self) -> int:
        """Number of constraint rows (multipliers); 0 for a sagittal model."""
        return constraints.n_constraints(self.model)

    @property
    def n_q(self) -> int:
        return self.model.n_q

    @property
    def n_m(self) -> int:
        return self.model.n_muscles


def muscle_constants(model: Model) -> list[muscle.MuscleConstants]:
    kT = muscle.tendon_stiffness_kT(model.muscle_model.tendon_strain_at_one_norm_force)
    return [muscle.MuscleConstants(
        m.max_isometric_force_N, m.optimal_fiber_length_m, m.tendon_slack_length_m, m.pennation_angle_rad,
        m.max_contraction_velocity_lopt_per_s, kT, model.muscle_model.passive_fiber_strain_at_one_norm_force,
        model.muscle_model.fiber_damping) for m in model.muscles]


def path_lengths(model: Model, q) -> ca.SX:
    """Musculotendon lengths (m) from the path polynomials."""
    index = {c: i for i, c in enumerate(model.coordinates)}
    out = []
    for m in model.muscles:
        qs = [q[index[c]] for c in m.coordinates]
        val = 0
        for e, c in zip(m.path.exponents, m.path.coefficients_m):
            term = c
            for qi, p in zip(qs, e):
                if p:
                    term = term * qi ** p
            val = val + term
        out.append(val)
    return ca.vertcat(*out) if out else ca.SX.zeros(0)


def build_dynamics(model: Model) -> Dynamics:
    s = multibody.tree_symbols(model)
    n_m = model.n_muscles
    args = [s.q, s.qd, s.qdd, s.xp, s.vp, s.ap]
    names = ["q", "qd", "qdd", "xp", "vp", "ap"]

    tau = multibody.generalized_forces(model, s)
    inverse_dynamics = ca.Function("inverse_dynamics", args, [tau[0], tau[1:]], names,
                                   ["platform_force", "joint_moments"])
    reaction = support = None
    if not model.is_3d:
        force, moment = multibody.platform_reaction(model, s)
        cop = contact.center_of_pressure_x(model, force, moment)
        reaction = ca.Function("reaction", args, [force, moment, cop], names, ["force", "moment", "cop_x"])
        support = ca.Function("support", args, [contact.support_margins(model, force, moment)], names, ["margins"])

    big_q, big_qd, big_qdd = ca.vertcat(s.xp, s.q), ca.vertcat(s.vp, s.qd), ca.vertcat(s.ap, s.qdd)
    c = multibody.center_of_mass(model, s)
    cv = ca.jacobian(c, big_q) @ big_qd
    ca_ = ca.jacobian(cv, big_q) @ big_qd + ca.jacobian(cv, big_qd) @ big_qdd
    com = ca.Function("com", args, [c, cv, ca_], names, ["position", "velocity", "acceleration"])

    theta = multibody.hat_angle(model, s)
    omega = ca.jacobian(theta, s.q) @ s.qd
    hat = ca.Function("hat", [s.q, s.qd], [theta, omega], ["q", "qd"], ["theta", "omega"])

    l_mt = path_lengths(model, s.q)
    jac = ca.jacobian(l_mt, s.q)  # n_m x n_q
    paths = ca.Function("paths", [s.q, s.qd], [l_mt, jac @ s.qd, -jac.T], ["q", "qd"],
                        ["l_mt", "v_mt", "moment_arms"])

    consts = muscle_constants(model)
    a, ft, dft = ca.SX.sym("a", n_m), ca.SX.sym("ft_n", n_m), ca.SX.sym("dft_n", n_m)
    lmt_s, vmt_s = ca.SX.sym("l_mt", n_m), ca.SX.sym("v_mt", n_m)
    res, lmn, vmn, rate, rigid = [], [], [], [], []
    for i, k in enumerate(consts):
        r_i, l_i, v_i = muscle.contraction_residual(k, a[i], ft[i], dft[i], lmt_s[i], vmt_s[i])
        res.append(r_i), lmn.append(l_i), vmn.append(v_i)
        rate.append(muscle.tendon_force_derivative(k, a[i], ft[i], lmt_s[i], vmt_s[i]))
        rigid.append(muscle.rigid_tendon_force(k, a[i], lmt_s[i], vmt_s[i]))
    contraction = ca.Function("contraction", [a, ft, dft, lmt_s, vmt_s],
                              [ca.vertcat(*res), ca.vertcat(*lmn), ca.vertcat(*vmn)],
                              ["a", "ft_n", "dft_n", "l_mt", "v_mt"], ["residual", "lm_n", "vm_n"])
    tendon_force_rate = ca.Function("tendon_force_rate", [a, ft, lmt_s, vmt_s], [ca.vertcat(*rate)],
                                    ["a", "ft_n", "l_mt", "v_mt"], ["dft_n"])
    rigid_tendon_force = ca.Function("rigid_tendon_force", [a, lmt_s, vmt_s], [ca.vertcat(*rigid)],
                                     ["a", "l_mt", "v_mt"], ["ft_n"])
    fmax = ca.DM([m.max_isometric_force_N for m in model.muscles])
    muscle_moments = ca.Function("muscle_moments", [s.q, ft], [(-jac.T) @ (fmax * ft)], ["q", "ft_n"],
                                 ["joint_moments"])
    passive_fn = ca.Function("passive", [s.q, s.qd], [passive.passive_moments(model, s.q, s.qd)], ["q", "qd"],
                             ["joint_moments"])
    mm = model.muscle_model
    e = ca.SX.sym("e", n_m)
    activation_rate = ca.Function(
        "activation_rate", [e, a],
        [activation.activation_derivative(e, a, mm.activation_time_constant_s, mm.deactivation_time_constant_s,
                                          mm.activation_smoothing)], ["e", "a"], ["adot"])
    energy = ca.Function("energy", [s.q, s.qd, s.xp, s.vp],
                         [multibody.kinetic_energy(model, s), multibody.potential_energy(model, s)],
                         ["q", "qd", "xp", "vp"], ["kinetic", "potential"])
    origins = ca.Function("origins", [s.q, s.xp], [ca.horzcat(*[s.origins[b.name] for b in model.bodies])],
                          ["q", "xp"], ["origins"])
    dyn = Dynamics(model, inverse_dynamics, reaction, support, com, hat, paths, contraction, tendon_force_rate,
                   rigid_tendon_force, muscle_moments, passive_fn, activation_rate, energy, origins, fmax)
    if model.is_3d:
        _add_feet_constraints(dyn, s)
    return dyn


def foot_targets(model: Model, s: multibody.TreeSymbols) -> constraints.FootTargets:
    """Each foot body's pose (relative to the platform) at the default posture, and the locked values."""
    q0 = model.default_posture_rad()
    poses = []
    for f in model.feet:
        fn = ca.Function("pose", [s.q, s.xp], [s.origins[f.body] - ca.SX(list(model.root_offset_m)),
                                               s.rotations[f.body]])
        p0, r0 = fn(q0, 0.0)
        poses.append((np.array(p0).ravel(), np.array(r0)))
    locked = {c: q0[model.coordinates.index(c)] for f in model.feet for c in f.locked_coordinates}
    return constraints.FootTargets(tuple(poses), locked)


def _add_feet_constraints(dyn: Dynamics, s: multibody.TreeSymbols) -> None:
    model = dyn.model
    targets = foot_targets(model, s)
    # relative to the platform: independent of xp (substituted so the expression is free of it)
    phi = ca.substitute(constraints.position_constraints(model, s.q, s.rotations, s.origins, s.xp, targets),
                        s.xp, ca.SX(0))
    jac = ca.jacobian(phi, s.q)
    dyn.constraints = ca.Function("constraints", [s.q], [phi, jac], ["q"], ["phi", "J"])
    bias = ca.jacobian(jac @ s.qd, s.q) @ s.qd
    dyn.constraint_bias = ca.Function("constraint_bias", [s.q, s.qd], [bias], ["q", "qd"], ["dJ_qd"])
    b = constraints.BAUMGARTE_RATE
    dyn.constraint_acceleration = ca.Function(
        "constraint_acceleration", [s.q, s.qd, s.qdd], [jac @ s.qdd + bias + 2 * b * (jac @ s.qd) + b * b * phi],
        ["q", "qd", "qdd"], ["residual"])
    lam = ca.SX.sym("lam", constraints.n_constraints(model))
    if constraints.root_foot_rows(model):
        dyn.balance = ca.Function("balance", [s.q, s.qd, s.qdd, s.xp, s.vp, s.ap, lam],
                                  [constraints.balance(model, s, lam)],
                                  ["q", "qd", "qdd", "xp", "vp", "ap", "lam"], ["residual"])
    planes = constraints.sole_planes(model, targets)
    dyn.sole_planes = planes
    dyn.foot_support = ca.Function("foot_support", [lam], [constraints.support_margins(model, planes, lam)],
                                   ["lam"], ["margins"])
    dyn.foot_cop = ca.Function("foot_cop", [lam], [constraints.centers_of_pressure(model, planes, lam)],
                               ["lam"], ["cop"])
    r = s.rotations[model.hat_body]
    dyn.hat_pitch_roll = ca.Function("hat_pitch_roll", [s.q], [ca.vertcat(multibody.hat_lean(r, (1.0, 0.0, 0.0)),
                                                                          multibody.hat_lean(r, (0.0, 0.0, 1.0)))],
                                     ["q"], ["pitch_roll"])


def mass_matrix_and_bias(dyn: Dynamics):
    """Functions M(q) (n_q x n_q, kg m^2) and bias(q, qd, xp, vp, ap) (N m) with tau = M qdd + bias."""
    n = dyn.n_q
    q, qd, qdd = ca.SX.sym("q", n), ca.SX.sym("qd", n), ca.SX.sym("qdd", n)
    xp, vp, ap = ca.SX.sym("xp"), ca.SX.sym("vp"), ca.SX.sym("ap")
    _, tau = dyn.inverse_dynamics(q, qd, qdd, xp, vp, ap)
    mass = ca.jacobian(tau, qdd)
    bias = ca.substitute(tau, qdd, ca.SX.zeros(n))
    return (ca.Function("mass_matrix", [q], [ca.substitute(mass, qdd, ca.SX.zeros(n))]),
            ca.Function("bias", [q, qd, xp, vp, ap], [bias]))
