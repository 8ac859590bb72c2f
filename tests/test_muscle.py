"""Muscle, activation and passive-moment functions: FD derivatives and internal consistency."""
from __future__ import annotations

import casadi as ca
import numpy as np
import pytest

from colloc_balance.dynamics import muscle as mus


def test_moment_arms_are_ad_gradient_of_lengths(dyn):
    rng = np.random.default_rng(0)
    q = np.radians([3.0, 20.0, 30.0]) + rng.normal(0, 0.05, 3)
    _, _, arms = dyn.paths(q, np.zeros(3))
    h = 1e-6
    fd = np.stack([-(np.array(dyn.paths(q + h * e, np.zeros(3))[0]) - np.array(dyn.paths(q - h * e, np.zeros(3))[0]))
                   .ravel() / (2 * h) for e in np.eye(3)])
    # lengths ~0.5 m: round-off ~ 1e-16 * 0.5 / 1e-6 ~ 1e-10 m
    np.testing.assert_allclose(np.array(arms), fd, atol=1e-8)


def test_mtu_velocity_is_length_rate(dyn):
    q, qd = np.radians([3.0, 20.0, 30.0]), np.array([0.3, -0.5, 1.0])
    _, v, arms = dyn.paths(q, qd)
    np.testing.assert_allclose(np.array(v).ravel(), -(np.array(arms).T @ qd), atol=1e-14)


def test_explicit_rate_satisfies_implicit_residual(dyn):
    rng = np.random.default_rng(2)
    n = dyn.n_m
    q, qd = np.radians([5.0, 10.0, 20.0]), rng.normal(0, 0.5, 3)
    l_mt, v_mt, _ = dyn.paths(q, qd)
    a = rng.uniform(0.05, 1.0, n)
    ft = rng.uniform(0.05, 0.8, n)
    dft = dyn.tendon_force_rate(a, ft, l_mt, v_mt)
    res, lm, vm = dyn.contraction(a, ft, dft, l_mt, v_mt)
    # round-off of sinh/asinh inversions on O(1) normalised forces
    np.testing.assert_allclose(np.array(res).ravel(), 0.0, atol=1e-10)


def test_contraction_residual_jacobian_matches_finite_differences(dyn):
    n = dyn.n_m
    x = ca.SX.sym("x", 5 * n)
    res = dyn.contraction(x[:n], x[n:2 * n], x[2 * n:3 * n], x[3 * n:4 * n], x[4 * n:])[0]
    f = ca.Function("f", [x], [res])
    jac = ca.Function("j", [x], [ca.jacobian(res, x)])
    l_mt = np.array(dyn.paths(np.radians([5.0, 10.0, 20.0]), np.zeros(3))[0]).ravel()
    x0 = np.concatenate([np.full(n, 0.3), np.full(n, 0.4), np.full(n, 0.5), l_mt, np.full(n, 0.05)])
    h = 1e-7
    j = np.array(jac(x0))
    for k in range(0, 5 * n, 7):  # every 7th column covers all five argument blocks
        e = np.zeros(5 * n)
        e[k] = h
        fd = (np.array(f(x0 + e)) - np.array(f(x0 - e))).ravel() / (2 * h)
        np.testing.assert_allclose(j[:, k], fd, rtol=1e-5, atol=1e-5)


def test_rigid_tendon_matches_stiff_limit(dyn, model):
    """An elastic tendon at equilibrium with the tendon force gives the rigid-tendon force as kT grows."""
    m = model.muscles[33]  # soleus: long tendon, the strongest test
    assert m.name == "soleus"
    base = dict(max_isometric_force_N=m.max_isometric_force_N, optimal_fiber_length_m=m.optimal_fiber_length_m,
                tendon_slack_length_m=m.tendon_slack_length_m, pennation_angle_rad=m.pennation_angle_rad,
                max_contraction_velocity_lopt_per_s=10.0, e0=0.6, fiber_damping=0.0)
    l_mt = m.tendon_slack_length_m + m.optimal_fiber_length_m * np.cos(m.pennation_angle_rad)
    rigid = float(mus.rigid_tendon_force(mus.MuscleConstants(kT=1.0, **base), 0.5, l_mt, 0.0))
    ft = ca.SX.sym("ft")
    stiff = mus.MuscleConstants(kT=1e5, **base)
    res = mus.contraction_residual(stiff, 0.5, ft, 0.0, l_mt, 0.0)[0]
    root = ca.rootfinder("r", "newton", ca.Function("g", [ft], [res]))
    assert float(root(rigid)) == pytest.approx(rigid, rel=1e-3)


def test_activation_time_constants(dyn):
    n = dyn.n_m
    up = np.array(dyn.activation_rate(np.ones(n), np.zeros(n))).ravel()
    down = np.array(dyn.activation_rate(np.zeros(n), np.ones(n))).ravel()
    # at a = 0 and e = 1 (f ~ 1): da/dt = 1 / (0.015 * 0.5); at a = 1, e = 0: -(2 / 0.060)
    assert up[0] == pytest.approx(1 / (0.015 * 0.5), rel=1e-6)
    assert down[0] == pytest.approx(-2.0 / 0.060, rel=1e-6)


def test_passive_moments_resist_range_limits(dyn):
    z = np.zeros(3)
    low = np.array(dyn.passive(np.radians([-45.0, -5.0, -40.0]), z)).ravel()
    high = np.array(dyn.passive(np.radians([40.0, 130.0, 110.0]), z)).ravel()
    assert np.all(low > 0) and np.all(high < 0)
    mid = np.array(dyn.passive(np.radians([5.0, 20.0, 20.0]), z)).ravel()
    assert np.all(np.abs(mid) < 0.5)  # limit torques are negligible mid-range


def test_collocation_point_function_jacobian_matches_finite_differences(model, dyn):
    """Every derivative the NLP uses at a collocation point (dynamics, residuals, support, cost signals)."""
    from colloc_balance.transcription.point import point_function

    f = point_function(model, dyn, True, 0.02)
    n_x, n_u, n_m = f.size1_in(0), f.size1_in(1), f.size1_in(2)
    x, u, e, p = (ca.SX.sym(n, k) for n, k in (("x", n_x), ("u", n_u), ("e", n_m), ("p", 3)))
    z = ca.vertcat(x, u, e, p)
    outs = ca.vertcat(*f(x, u, e, p))
    fn = ca.Function("o", [z], [outs])
    jac = ca.Function("j", [z], [ca.jacobian(outs, z)])
    rng = np.random.default_rng(4)
    n_q = model.n_q
    x0 = np.concatenate([np.radians([5, 10, 20]), rng.normal(0, 0.5, 3), rng.uniform(0.05, 0.5, n_m),
                         rng.uniform(0.05, 0.5, n_m)])
    z0 = np.concatenate([x0, rng.normal(0, 2, n_u), rng.uniform(0.05, 0.9, n_m), [-0.03, -0.2, 3.0]])
    j = np.array(jac(z0))
    h = 1e-6
    for k in range(0, len(z0), 5):  # every 5th input column covers states, controls, excitations, platform
        d = np.zeros(len(z0))
        d[k] = h
        fd = (np.array(fn(z0 + d)) - np.array(fn(z0 - d))).ravel() / (2 * h)
        scale = np.maximum(1.0, np.abs(fd))
        # central differences, h = 1e-6: truncation ~h^2 |f'''| plus round-off ~1e-16 |f| / h, relative 1e-5
        assert np.all(np.abs(j[:, k] - fd) <= 1e-5 * scale), (k, np.max(np.abs(j[:, k] - fd) / scale))
