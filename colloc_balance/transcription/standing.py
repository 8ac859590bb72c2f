"""Quiet standing (formulation section 5): least sum of squared activations that hold a posture still.

Static optimisation at the posture q0 (rad) with zero velocities and accelerations on a
still platform:

    min  sum_j a_j^2
    s.t. inverse dynamics(q0, 0, 0) = muscle moments(q0, ft) + passive moments(q0, 0)
         contraction residual(a, ft, dft = 0, l_mt(q0), v_mt = 0) = 0     (elastic tendon)
         CoP between heel and toe, vertical force >= 0
         a_min <= a <= 1

The steady-state excitation equals the activation (da/dt = 0 when e = a).

3D models (feet held on the platform): the feet constraints' multipliers lambda are unknowns too,
inverse dynamics = muscle + passive moments + J^T lambda (all coordinates, the pelvis's six
included), and each foot's CoP must lie inside its sole with its vertical force >= 0.
"""
from __future__ import annotations

from dataclasses import dataclass, field

import casadi as ca
import numpy as np

from colloc_balance.dynamics import constraints
from colloc_balance.dynamics.system import Dynamics, build_dynamics
from colloc_balance.model.model import Model

#: Lower bound of activation (-): keeps the explicit contraction dynamics defined (a fL > 0).
MIN_ACTIVATION = 0.01


@dataclass
class StandingSolution:
    """Result of the static optimisation (SI units)."""

    posture_rad: np.ndarray
    activation: np.ndarray
    tendon_force_n: np.ndarray
    cop_x_m: float
    com_x_m: float
    joint_moments_N_m: np.ndarray
    equilibrium_residual_N_m: float
    success: bool
    status: str
    muscle_names: list[str] = field(default_factory=list)
    #: 3D models: the feet constraints' multipliers (N, N m; ``dynamics.constraints``), else None
    multipliers: np.ndarray | None = None

    @property
    def excitation(self) -> np.ndarray:
        return self.activation

    def state(self, elastic: bool) -> np.ndarray:
        """The state vector [q (rad), qd = 0, a (, tendon force N)] of quiet standing, as the transcription
        and the explicit dynamics order it."""
        return np.concatenate([self.posture_rad, np.zeros(len(self.posture_rad)), self.activation]
                              + ([self.tendon_force_n] if elastic else []))

    def active_muscles(self, threshold: float = 0.02) -> list[tuple[str, float]]:
        """(name, activation) of muscles above ``threshold``, most active first."""
        idx = np.argsort(-self.activation)
        return [(self.muscle_names[i], float(self.activation[i])) for i in idx if self.activation[i] > threshold]


def solve_standing(model: Model, posture_rad=None, dyn: Dynamics | None = None, rigid_tendon: bool = False,
                   min_activation: float = MIN_ACTIVATION, verbose: bool = False) -> StandingSolution:
    """Solve the quiet-standing static optimisation at ``posture_rad`` (default: the model's posture)."""
    dyn = dyn or build_dynamics(model)
    q0 = np.asarray(model.default_posture_rad() if posture_rad is None else posture_rad, float)
    if model.is_3d:
        return _solve_standing_3d(model, dyn, q0, rigid_tendon, min_activation, verbose)
    z = np.zeros(model.n_q)
    n_m = model.n_muscles
    a = ca.MX.sym("a", n_m)
    l_mt, _, _ = dyn.paths(q0, z)
    _, tau_needed = dyn.inverse_dynamics(q0, z, z, 0, 0, 0)
    tau_pass = dyn.passive(q0, z)
    if rigid_tendon:
        ft = dyn.rigid_tendon_force(a, l_mt, ca.DM.zeros(n_m))
        x, g_muscle = a, ca.MX.zeros(0)
        lbx, ubx, x0 = [min_activation] * n_m, [1.0] * n_m, [0.05] * n_m
    else:
        ft = ca.MX.sym("ft", n_m)
        x = ca.vertcat(a, ft)
        g_muscle = dyn.contraction(a, ft, ca.DM.zeros(n_m), l_mt, ca.DM.zeros(n_m))[0]
        lbx = [min_activation] * n_m + [0.0] * n_m
        ubx = [1.0] * n_m + [5.0] * n_m
        x0 = [0.05] * n_m + [0.05] * n_m
    g_eq = tau_needed - dyn.muscle_moments(q0, ft) - tau_pass
    g = ca.vertcat(g_muscle, g_eq)
    nlp = {"x": x, "f": ca.sumsqr(a), "g": g}
    opts = {"ipopt.print_level": 5 if verbose else 0, "print_time": False, "ipopt.tol": 1e-10,
            "ipopt.constr_viol_tol": 1e-10}
    solver = ca.nlpsol("standing", "ipopt", nlp, opts)
    res = solver(x0=x0, lbx=lbx, ubx=ubx, lbg=0, ubg=0)
    stats = solver.stats()
    xs = np.array(res["x"]).ravel()
    a_opt = xs[:n_m]
    ft_opt = (np.array(dyn.rigid_tendon_force(a_opt, l_mt, np.zeros(n_m))).ravel() if rigid_tendon
              else xs[n_m:])
    force, moment, cop = dyn.reaction(q0, z, z, 0, 0, 0)
    com = np.array(dyn.com(q0, z, z, 0, 0, 0)[0]).ravel()
    resid = np.array(tau_needed - dyn.muscle_moments(q0, ft_opt) - tau_pass).ravel()
    support = np.array(dyn.support(q0, z, z, 0, 0, 0)).ravel()
    ok = bool(stats["success"]) and bool(np.all(support >= 0))
    status = stats["return_status"] if np.all(support >= 0) else "CoP outside the base of support"
    return StandingSolution(q0, a_opt, ft_opt, float(cop), float(com[0]), np.array(tau_needed).ravel(),
                            float(np.max(np.abs(resid))), ok, status, [m.name for m in model.muscles])


def _solve_standing_3d(model: Model, dyn: Dynamics, q0: np.ndarray, rigid_tendon: bool, min_activation: float,
                       verbose: bool) -> StandingSolution:
    z = np.zeros(model.n_q)
    n_m, n_c = model.n_muscles, dyn.n_c
    weight = model.body_weight_N
    l_mt, _, _ = dyn.paths(q0, z)
    _, tau_needed = dyn.inverse_dynamics(q0, z, z, 0, 0, 0)
    tau_pass = dyn.passive(q0, z)
    jac = dyn.constraints(q0)[1]
    a, lam_s = ca.MX.sym("a", n_m), ca.MX.sym("lam_s", n_c)
    lam = lam_s * weight  # scaled: body weights
    if rigid_tendon:
        ft, g_muscle, x = dyn.rigid_tendon_force(a, l_mt, ca.DM.zeros(n_m)), ca.MX.zeros(0), ca.vertcat(a, lam_s)
        lbx, ubx, x0 = [min_activation] * n_m, [1.0] * n_m, [0.05] * n_m
    else:
        ft = ca.MX.sym("ft", n_m)
        x = ca.vertcat(a, ft, lam_s)
        g_muscle = dyn.contraction(a, ft, ca.DM.zeros(n_m), l_mt, ca.DM.zeros(n_m))[0]
        lbx, ubx, x0 = [min_activation] * n_m + [0.0] * n_m, [1.0] * n_m + [5.0] * n_m, [0.05] * (2 * n_m)
    half = np.zeros(n_c)  # initial guess: half the weight on each foot
    for k in range(len(model.feet)):
        half[sum(6 + len(f.locked_coordinates) for f in model.feet[:k]) + 1] = 0.5
    lbx, ubx, x0 = lbx + [-10.0] * n_c, ubx + [10.0] * n_c, x0 + list(half)
    n_root = constraints.root_foot_rows(model)  # a foot that is the root: its wrench from the whole body's balance
    g_eq = (tau_needed - dyn.muscle_moments(q0, ft) - tau_pass - ca.mtimes(jac.T, lam[n_root:])) / (0.1 * weight)
    if n_root:
        g_eq = ca.vertcat(g_eq, dyn.balance(q0, z, z, 0, 0, 0, lam) / weight)
    margins = dyn.foot_support(lam) / weight
    g = ca.vertcat(g_muscle, g_eq, margins)
    n_eq = g_muscle.shape[0] + g_eq.shape[0]
    nlp = {"x": x, "f": ca.sumsqr(a), "g": g}
    opts = {"ipopt.print_level": 5 if verbose else 0, "print_time": False, "ipopt.tol": 1e-10,
            "ipopt.constr_viol_tol": 1e-10}
    solver = ca.nlpsol("standing", "ipopt", nlp, opts)
    res = solver(x0=x0, lbx=lbx, ubx=ubx, lbg=[0.0] * n_eq + [0.0] * margins.shape[0],
                 ubg=[0.0] * n_eq + [np.inf] * margins.shape[0])
    stats = solver.stats()
    xs = np.array(res["x"]).ravel()
    a_opt = xs[:n_m]
    ft_opt = (np.array(dyn.rigid_tendon_force(a_opt, l_mt, np.zeros(n_m))).ravel() if rigid_tendon
              else xs[n_m:2 * n_m])
    lam_opt = xs[-n_c:] * weight
    resid = np.array(tau_needed - dyn.muscle_moments(q0, ft_opt) - tau_pass - jac.T @ lam_opt[n_root:]).ravel()
    support = np.array(dyn.foot_support(lam_opt)).ravel()
    com = np.array(dyn.com(q0, z, z, 0, 0, 0)[0]).ravel()
    ok = bool(stats["success"]) and bool(np.all(support >= -1e-6 * weight))
    status = stats["return_status"] if ok or not stats["success"] else "a CoP outside its sole"
    return StandingSolution(q0, a_opt, ft_opt, combined_cop_x(dyn, lam_opt), float(com[0]),
                            np.array(tau_needed).ravel(), float(np.max(np.abs(resid))), ok, status,
                            [m.name for m in model.muscles], lam_opt)


def combined_cop_x(dyn: Dynamics, lam) -> float:
    """x (m, ground) of the centre of pressure of both feet together (3D models)."""
    cop = np.array(dyn.foot_cop(lam)).ravel()
    num = den = 0.0
    for k, plane in enumerate(dyn.sole_planes):
        su, sv, fy = cop[3 * k:3 * k + 3]
        x = plane.origin[0] + su * plane.u[0] + sv * plane.v[0]
        num, den = num + x * fy, den + fy
    return float(num / den)


def format_standing(model: Model, sol: StandingSolution) -> str:
    """One screen: posture, CoM and CoP relative to the ankle, active muscles."""
    deg = np.degrees(sol.posture_rad)
    lines = [f"quiet standing of {model.name}: {sol.status}",
             ("posture (deg, m for translations): " if model.is_3d else "posture (deg): ") + ", ".join(
                 f"{c} {v:+.2f}" if j.type == "revolute" else f"{c} {p:+.4f}"
                 for c, v, p, j in zip(model.coordinates, deg, sol.posture_rad, model.joints))]
    if model.is_3d:
        lam = sol.multipliers
        k = 0
        for f in model.feet:
            lines.append(f"  {f.body}: force (x, y, z) {lam[k]:+.1f} {lam[k + 1]:+.1f} {lam[k + 2]:+.1f} N, "
                         f"moment {lam[k + 3]:+.2f} {lam[k + 4]:+.2f} {lam[k + 5]:+.2f} N m")
            k += 6 + len(f.locked_coordinates)
        lines.append(f"CoM x (ground): {sol.com_x_m * 100:+.2f} cm;  CoP of both feet x: {sol.cop_x_m * 100:+.2f} cm "
                     "(heels at x = 0)")
    else:
        lines.append(f"CoM ahead of the ankle: {sol.com_x_m * 100:+.2f} cm;  CoP: {sol.cop_x_m * 100:+.2f} cm "
                     f"(heel {model.contact.heel_x_m * 100:+.1f} cm, toe {model.contact.toe_x_m * 100:+.1f} cm)")
    lines += [("joint moments needed, without the feet (N m; N for translations): " if model.is_3d
               else "joint moments needed (N m): ") + ", ".join(
                  f"{c} {v:+.2f}" for c, v in zip(model.coordinates, sol.joint_moments_N_m)),
              f"equilibrium residual: {sol.equilibrium_residual_N_m:.2e} N m;  "
              f"sum a^2 = {float(np.sum(sol.activation ** 2)):.4f}",
              "active muscles (a > 0.02):"]
    lines += [f"  {n:<12} a = {a:.3f}" for n, a in sol.active_muscles()] or ["  none"]
    return "\n".join(lines)
