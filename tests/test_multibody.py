"""Multibody dynamics: Lagrange vs Newton-Euler, energy conservation, reactions, FD derivatives."""
from __future__ import annotations

import casadi as ca
import numpy as np
import pytest
from scipy.integrate import solve_ivp

from colloc_balance.dynamics.system import mass_matrix_and_bias


def _lagrange_forces(dyn, q, qd, qdd, xp, vp, ap):
    """tau = d/dt dL/dqd - dL/dq from the energy functions (independent of the Newton-Euler code)."""
    n = dyn.n_q
    qs, qds, xs, vs = ca.SX.sym("q", n), ca.SX.sym("qd", n), ca.SX.sym("x"), ca.SX.sym("v")
    ke, pe = dyn.energy(qs, qds, xs, vs)
    lag = ke - pe
    big_q, big_qd = ca.vertcat(xs, qs), ca.vertcat(vs, qds)
    p = ca.gradient(lag, big_qd)
    qdds, as_ = ca.SX.sym("qdd", n), ca.SX.sym("a")
    big_qdd = ca.vertcat(as_, qdds)
    dp = ca.jacobian(p, big_q) @ big_qd + ca.jacobian(p, big_qd) @ big_qdd
    tau = dp - ca.gradient(lag, big_q)
    f = ca.Function("lagrange", [qs, qds, qdds, xs, vs, as_], [tau])
    return np.array(f(q, qd, qdd, xp, vp, ap)).ravel()


def test_newton_euler_equals_lagrange(dyn):
    rng = np.random.default_rng(3)
    for _ in range(10):
        q, qd, qdd = rng.uniform(-1, 1, 3), rng.normal(0, 2, 3), rng.normal(0, 10, 3)
        xp, vp, ap = rng.normal(size=3)
        fp, tau = dyn.inverse_dynamics(q, qd, qdd, xp, vp, ap)
        ne = np.concatenate([[float(fp)], np.array(tau).ravel()])
        # 1e-9 relative: both are exact expressions of the same mechanics, differing by round-off only
        np.testing.assert_allclose(ne, _lagrange_forces(dyn, q, qd, qdd, xp, vp, ap), rtol=1e-9, atol=1e-9)


def test_unactuated_model_conserves_energy(dyn):
    mass, bias = mass_matrix_and_bias(dyn)
    n = dyn.n_q

    def rhs(_t, y):
        q, qd = y[:n], y[n:]
        qdd = np.linalg.solve(np.array(mass(q)), -np.array(bias(q, qd, 0, 0, 0)).ravel())
        return np.concatenate([qd, qdd])

    y0 = np.concatenate([np.radians([5.0, 10.0, -20.0]), [0.5, -1.0, 2.0]])
    sol = solve_ivp(rhs, (0.0, 1.0), y0, method="DOP853", rtol=1e-11, atol=1e-11)
    assert sol.success
    energies = [float(sum(dyn.energy(y[:n], y[n:], 0, 0))) for y in sol.y.T]
    drift = max(abs(e - energies[0]) for e in energies)
    # the body falls ~1 m (|E| ~ 700 J moves to kinetic): the integrator's 1e-11 tolerance bounds drift << 1e-5 J
    assert drift < 1e-5, drift
    assert max(abs(float(dyn.energy(y[:n], y[n:], 0, 0)[0])) for y in sol.y.T) > 10.0  # it really moved


def test_static_reaction_is_weight_and_cop_under_com(dyn, model):
    q = np.array(model.default_posture_rad())
    z = np.zeros(3)
    force, moment, cop = dyn.reaction(q, z, z, 0, 0, 0)
    weight = model.total_mass_kg * 9.80665
    assert float(force[1]) == pytest.approx(weight, rel=1e-12)
    assert float(force[0]) == pytest.approx(0.0, abs=1e-9)
    com = np.array(dyn.com(q, z, z, 0, 0, 0)[0]).ravel()
    assert float(cop) == pytest.approx(com[0], abs=1e-12)


def test_horizontal_reaction_is_mass_times_com_acceleration(dyn, model):
    rng = np.random.default_rng(5)
    q, qd, qdd = rng.uniform(-0.5, 0.5, 3), rng.normal(0, 1, 3), rng.normal(0, 5, 3)
    ap = 3.9
    force, _, _ = dyn.reaction(q, qd, qdd, 0.05, 0.3, ap)
    acc = np.array(dyn.com(q, qd, qdd, 0.05, 0.3, ap)[2]).ravel()
    np.testing.assert_allclose(np.array(force).ravel()[:2],
                               model.total_mass_kg * (acc[:2] - np.array([0, -9.80665])), rtol=1e-12)
    fp, _ = dyn.inverse_dynamics(q, qd, qdd, 0.05, 0.3, ap)
    assert float(fp) == pytest.approx(float(force[0]), rel=1e-12)  # platform axis is x


def test_inverse_dynamics_jacobian_matches_finite_differences(dyn):
    """AD derivatives used by the NLP (d tau / d q, qd, qdd) against central differences."""
    rng = np.random.default_rng(7)
    q, qd, qdd = rng.uniform(-0.5, 0.5, 3), rng.normal(0, 1, 3), rng.normal(0, 5, 3)
    x = ca.SX.sym("x", 9)
    tau = dyn.inverse_dynamics(x[:3], x[3:6], x[6:9], 0.0, 0.1, 2.0)[1]
    jac = ca.Function("j", [x], [ca.jacobian(tau, x)])
    f = ca.Function("f", [x], [tau])
    x0 = np.concatenate([q, qd, qdd])
    h = 1e-6
    fd = np.stack([(np.array(f(x0 + h * e)) - np.array(f(x0 - h * e))).ravel() / (2 * h) for e in np.eye(9)], 1)
    # central differences: truncation O(h^2 * f''') ~ 1e-10 plus round-off ~ 1e-16 * |tau| / h ~ 1e-8
    np.testing.assert_allclose(np.array(jac(x0)), fd, rtol=1e-6, atol=1e-6)


def test_hat_angle_is_chain_sum(dyn):
    q = np.radians([4.0, 10.0, 25.0])
    theta, omega = dyn.hat(q, np.array([0.1, 0.2, 0.3]))
    # HAT forward tilt = ankle dorsiflexion - knee flexion + hip flexion for this chain
    assert float(theta) == pytest.approx(q[0] - q[1] + q[2], abs=1e-12)
    assert float(omega) == pytest.approx(0.1 - 0.2 + 0.3, abs=1e-12)
