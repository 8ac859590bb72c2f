"""The stabilised replay's parts on small systems with known answers: ZOH discretisation, the
finite-horizon Riccati recursion, the collocation interpolants, and tracking an unstable
inverted pendulum driven through a first-order (muscle-like) actuator."""
from __future__ import annotations

import math

import casadi as ca
import numpy as np
import pytest
from scipy.linalg import expm, solve_discrete_are

from colloc_balance.transcription.schemes import SCHEMES
from colloc_balance.verify.checks import verdict
from colloc_balance.verify.lqr import growth_rates, half_step_discretise, riccati_gains, zoh_discretise
from colloc_balance.verify.tracking import Gains, discretise_along, lqr_gains, replay, time_weighted_rms


def test_zoh_of_a_scalar_system_is_exact():
    a, b, h = np.array([[-3.0]]), np.array([[2.0]]), 0.1
    ad, bd = zoh_discretise(a, b, h)
    assert ad[0, 0] == pytest.approx(math.exp(-0.3), rel=1e-13)
    assert bd[0, 0] == pytest.approx(2.0 * (1 - math.exp(-0.3)) / 3.0, rel=1e-12)


def test_zoh_survives_stiff_modes():
    """A tendon-like mode of -1e6 /s over a 15 ms step: no overflow, the mode is simply gone."""
    a = np.diag([-1e6, 2.0])
    ad, bd = zoh_discretise(a, np.eye(2), 0.015)
    assert np.all(np.isfinite(ad)) and abs(ad[0, 0]) < 1e-300 + 1e-12
    assert ad[1, 1] == pytest.approx(math.exp(0.03), rel=1e-12)


def test_half_steps_of_a_constant_system_equal_one_step():
    rng = np.random.default_rng(3)
    a, b = rng.normal(size=(4, 4)), rng.normal(size=(4, 2))
    ad, bd = half_step_discretise(a, b, a, b, 0.02)
    ad1, bd1 = zoh_discretise(a, b, 0.02)
    np.testing.assert_allclose(ad, ad1, rtol=1e-12, atol=1e-14)
    np.testing.assert_allclose(bd, bd1, rtol=1e-12, atol=1e-14)


def test_long_horizon_riccati_reaches_the_stationary_gain():
    """Far from the horizon, the finite-horizon gain equals the discrete algebraic Riccati gain."""
    a = np.array([[0.0, 1.0], [9.81, 0.0]])  # inverted pendulum, 1 m
    b = np.array([[0.0], [1.0]])
    h = 0.01
    ad, bd = zoh_discretise(a, b, h)
    q, r = np.diag([100.0, 1.0]), np.array([[0.1]])
    n = 2000
    k = riccati_gains(np.repeat(ad[None], n, 0), np.repeat(bd[None], n, 0), np.full(n, h), q, r, np.zeros((2, 2)))
    p = solve_discrete_are(ad, bd, q * h, r * h)
    k_inf = np.linalg.solve(r * h + bd.T @ p @ bd, bd.T @ p @ ad)
    np.testing.assert_allclose(k[0], k_inf, rtol=1e-8)
    np.testing.assert_allclose(k[-1], k[-2])  # the end repeats the last step's gain


def test_growth_rates_of_a_saddle():
    a = np.diag([3.0, -5.0])
    h = 0.01
    ad = np.repeat(expm(a * h)[None], 100, 0)
    largest, mean = growth_rates(np.repeat(a[None], 101, 0), ad, 1.0)
    assert largest == pytest.approx(3.0)
    assert mean == pytest.approx(3.0, rel=1e-9)


@pytest.mark.parametrize("scheme, degree", [("hermite-simpson", 3), ("trapezoidal", 2)])
def test_interpolants_reproduce_their_polynomials(scheme, degree):
    """Each scheme's state interpolant is exact for the polynomials its scheme integrates exactly."""
    sch = SCHEMES[scheme]
    nodes = np.array([0.0, 0.3, 0.5, 1.2])
    t_pts = sch.point_times(nodes)
    c = np.array([0.7, -1.1, 0.4, 0.9])[:degree + 1]
    poly = np.polynomial.Polynomial(c)
    x = np.vstack([poly(t_pts), 2 * poly(t_pts)])
    f = np.vstack([poly.deriv()(t_pts), 2 * poly.deriv()(t_pts)])
    interp = sch.state_interpolant(nodes, x, f)
    t = np.linspace(0, 1.2, 97)
    np.testing.assert_allclose(interp(t), np.vstack([poly(t), 2 * poly(t)]), atol=1e-12)
    assert interp(0.41).shape == (2,)


# ---- an inverted pendulum driven through a first-order actuator (like activation dynamics)
G_L = 9.81     # g / l (1/s^2): open-loop unstable at sqrt(9.81) = 3.1 /s
GAIN = 40.0    # angular acceleration per unit activation (rad/s^2)
TAU = 0.05     # actuator time constant (s)


def pendulum(t, y, e):
    th, om, a = y
    return np.array([om, G_L * math.sin(th) + GAIN * (a - 0.5), (e[0] - a) / TAU])


def pendulum_jac_y(t, y, e):
    return np.array([[0, 1, 0], [G_L * math.cos(y[0]), 0, GAIN], [0, 0, -1 / TAU]])


def pendulum_jac_e(t, y, e):
    return np.array([[0.0], [0.0], [1 / TAU]])


def pendulum_reference():
    """An exact solution: theta*(t) = 0.1 sin(2t), activation and excitation by inverse dynamics."""
    def th(t):
        return 0.1 * math.sin(2 * t)

    def a_of(t):
        return 0.5 + (-0.4 * math.sin(2 * t) - G_L * math.sin(th(t))) / GAIN

    def y_ref(t):
        return np.array([th(t), 0.2 * math.cos(2 * t), a_of(t)])

    def e_ref(t, d=1e-6):
        return np.array([a_of(t) + TAU * (a_of(t + d) - a_of(t - d)) / (2 * d)])
    return y_ref, e_ref


def pendulum_gains(y_ref, e_ref, grid):
    a = np.array([pendulum_jac_y(t, y_ref(t), e_ref(t)) for t in grid])
    b = np.array([pendulum_jac_e(t, y_ref(t), e_ref(t)) for t in grid])
    lin = discretise_along(grid, a, b)
    q = np.diag([1 / math.radians(1) ** 2, (0.1 / math.radians(1)) ** 2, 0.0])
    return lqr_gains(lin, grid, q, np.eye(1) / 0.05 ** 2, q * 0.1)


def test_lqr_replay_follows_an_unstable_pendulum_that_open_loop_replay_loses():
    y_ref, e_ref = pendulum_reference()
    t_end = 5.0
    grid = np.linspace(0.0, t_end, 251)
    gains = pendulum_gains(y_ref, e_ref, grid)
    y0 = y_ref(0.0) + np.array([math.radians(0.05), 0.0, 0.0])  # a 0.05 deg start error
    t_rep = np.linspace(0, t_end, 51)
    zero = Gains(grid, np.zeros_like(gains.k))
    bounds = (-np.inf, np.inf)
    args = (pendulum, pendulum_jac_y, pendulum_jac_e, y_ref, e_ref)
    open_loop = replay(*args, zero, y0, grid[::25], bounds, t_rep)
    closed = replay(*args, gains, y0, grid[::25], bounds, t_rep)
    ref = np.array([y_ref(t) for t in t_rep]).T
    gap_open = np.degrees(np.nanmax(np.abs(open_loop.y_report[0] - ref[0])))
    gap_closed = np.degrees(np.max(np.abs(closed.y_report[0] - ref[0])))
    # e^(3.1 x 5) ~ 5e6: the open-loop replay falls over; the stabilised one stays within its start error
    assert gap_open > 20.0
    assert gap_closed < 0.06
    assert np.max(np.abs(closed.correction_accepted)) < 0.05


def test_correction_is_zero_on_an_exact_reference_and_grows_with_a_corrupted_state():
    y_ref, e_ref = pendulum_reference()
    grid = np.linspace(0.0, 2.0, 101)
    gains = pendulum_gains(y_ref, e_ref, grid)
    t_rep = np.linspace(0, 2.0, 21)
    args = (pendulum, pendulum_jac_y, pendulum_jac_e, y_ref, e_ref, gains)
    sizes = []
    for err_deg in (0.0, 0.1, 1.0):
        y0 = y_ref(0.0) + np.array([math.radians(err_deg), 0.0, 0.0])
        res = replay(*args, y0, grid[::10], (-np.inf, np.inf), t_rep, rtol=1e-10, atol=1e-12)
        sizes.append(np.max(np.abs(res.correction_accepted)))
    assert sizes[0] < 1e-5  # only integration and finite-difference error
    assert sizes[1] > 100 * sizes[0]
    assert sizes[2] == pytest.approx(10 * sizes[1], rel=0.05)  # linear in the error


def test_correction_is_clipped_to_the_bounds_but_reported_unclipped():
    y_ref, e_ref = pendulum_reference()
    grid = np.linspace(0.0, 1.0, 51)
    gains = pendulum_gains(y_ref, e_ref, grid)
    y0 = y_ref(0.0) + np.array([math.radians(20.0), 0.0, 0.0])
    seen = []

    def recording_pendulum(t, y, e):
        seen.append(np.array(e, float))
        return pendulum(t, y, e)

    res = replay(recording_pendulum, pendulum_jac_y, pendulum_jac_e, y_ref, e_ref, gains, y0, grid[::10],
                 (0.0, 1.0), np.linspace(0, 1.0, 11))
    e_total = np.array([e_ref(t) for t in res.t_accepted]).T + res.correction_accepted
    assert e_total.min() < 0.0  # the feedback asked for more than the bounds allow ...
    assert res.success
    seen = np.array(seen)
    assert seen.min() == 0.0 and seen.max() <= 1.0  # ... and the dynamics only ever saw the clipped excitation


def test_time_weighted_rms():
    t = np.array([0.0, 0.1, 1.0])
    v = np.array([[2.0, 2.0, 2.0], [0.0, 0.0, 3.0]])
    rms = time_weighted_rms(t, v)
    assert rms[0] == pytest.approx(2.0)
    # trapezoid over the uneven samples: (0 + 9) / 2 * 0.9 s over the 1 s window; the plain mean would give sqrt(3)
    assert rms[1] == pytest.approx(math.sqrt(4.05), rel=1e-12)


def test_verdict_names_the_deciding_figure():
    v = verdict({"com_cm": 0.2, "trunk_deg": 3.0, "gap": 0.5}, {"com_cm": 0.5, "trunk_deg": 1.0, "gap": 1.0})
    assert not v["accepted"] and v["failed"] == ["trunk_deg"]
    assert v["decided_by"] == {"figure": "trunk_deg", "value": 3.0, "limit": 1.0}
    ok = verdict({"com_cm": 0.2, "gap": 0.9}, {"com_cm": 0.5, "gap": 1.0})
    assert ok["accepted"] and ok["decided_by"]["figure"] == "gap"
    nan = verdict({"com_cm": float("nan")}, {"com_cm": 0.5})
    assert not nan["accepted"]


def _perturbed_states(ocp, rng, k: int = 3) -> list[np.ndarray]:
    """States near quiet standing: joints a few degrees off, some speed, mid activations, tendon forces +-10 %."""
    n_q, n_m = ocp.model.n_q, ocp.model.n_muscles
    y0 = ocp.standing.state(ocp.elastic)
    out = []
    for _ in range(k):
        y = np.array(y0, float).copy()
        y[:n_q] += np.radians(rng.uniform(-2, 2, n_q))
        y[n_q:2 * n_q] = rng.uniform(-0.5, 0.5, n_q)
        y[2 * n_q:2 * n_q + n_m] = rng.uniform(0.1, 0.6, n_m)
        if ocp.elastic:
            y[2 * n_q + n_m:] *= rng.uniform(0.9, 1.1, n_m)
        out.append(y)
    return out


def test_numeric_explicit_dynamics_equal_the_symbolic_ones_on_the_sagittal_model():
    """The replays' numeric solve of the accelerations (the 3D model's path) and its Jacobian against CasADi's
    symbolic ones, at perturbed states: equal to rounding (1e-9 relative to the largest entry; both are exact);
    df/de against central differences (1e-6 of the largest entry: the activation dynamics are smooth)."""
    from colloc_balance.problem.problem_file import load_problem
    from colloc_balance.transcription.ocp import build_ocp
    from colloc_balance.verify.simulate import explicit_dynamics, numeric, numeric_solve_parts

    root = __import__("pathlib").Path(__file__).resolve().parent.parent
    ocp = build_ocp(load_problem(root / "problems" / "set1_trunk.yaml").with_intervals(6))
    f_sym, j_sym = (numeric(fn) for fn in explicit_dynamics(ocp))
    f_num, j_num, ab = numeric_solve_parts(ocp)  # the 3D model's path, on the sagittal model
    rng = np.random.default_rng(3)
    plat = np.array([0.02, 0.3, 2.0])
    for y in _perturbed_states(ocp, rng):
        e = rng.uniform(0.01, 1.0, ocp.model.n_muscles)
        want_f, want_j = f_sym(y, e, plat)[0].copy(), j_sym(y, e, plat)[0].copy()
        np.testing.assert_allclose(f_num(y, e, plat), want_f, rtol=0, atol=1e-9 * np.max(np.abs(want_f)))
        np.testing.assert_allclose(j_num(y, e, plat), want_j, rtol=0, atol=1e-9 * np.max(np.abs(want_j)))
        b = ab(y, e, plat)[1]
        step = 1e-6
        fd = np.column_stack([(f_num(y, e + step * np.eye(len(e))[i], plat) - f_num(y, e - step * np.eye(len(e))[i],
                                                                                  plat)) / (2 * step)
                              for i in range(len(e))])
        np.testing.assert_allclose(b, fd, rtol=0, atol=1e-6 * np.max(np.abs(b)))


@pytest.mark.slow(seconds=20)
def test_numeric_explicit_dynamics_of_the_3d_model_hold_the_feet_and_differentiate_exactly():
    """3D: the numeric right-hand side equals the symbolic one (the feet constraints solved with the accelerations)
    and its Jacobian equals central differences of it (step 1e-6 of each state's scale: agreement to 1e-5 of the
    largest entry, the differences' own error)."""
    from colloc_balance.problem.problem_file import load_problem
    from colloc_balance.transcription.ocp import build_ocp
    from colloc_balance.verify.simulate import explicit_numeric, explicit_ydot

    root = __import__("pathlib").Path(__file__).resolve().parent.parent
    # the whole model, as every 3D case is replayed on it (the backward case would otherwise be the symmetric half)
    ocp = build_ocp(load_problem(root / "problems" / "3d" / "set1_trunk.yaml", {"symmetry": "none"}).with_intervals(4))
    f_num, j_num = explicit_numeric(ocp)
    rng = np.random.default_rng(4)
    plat = np.array([0.02, 0.3, 2.0])
    y = _perturbed_states(ocp, rng, 1)[0]
    e = rng.uniform(0.01, 1.0, ocp.model.n_muscles)
    sym = explicit_ydot(ocp)  # the right-hand side alone (its symbolic Jacobian takes 10 s to build)
    want = np.asarray(ca.Function("f", list(sym[:3]), [sym[3]])(y, e, plat)).ravel()
    got = f_num(y, e, plat)
    np.testing.assert_allclose(got, want, rtol=0, atol=1e-9 * np.max(np.abs(want)))
    jac = j_num(y, e, plat)
    step = 1e-6 * np.maximum(np.abs(y), 1e-2)
    fd = np.column_stack([(f_num(y + s * np.eye(len(y))[i], e, plat) - f_num(y - s * np.eye(len(y))[i], e, plat))
                          / (2 * s) for i, s in enumerate(step)])
    np.testing.assert_allclose(jac, fd, rtol=0, atol=1e-5 * np.max(np.abs(jac)))


def test_gap_growth_reads_when_a_replay_leaves_and_how_fast():
    """A gap growing as 0.01 deg e^(10 t), sampled every 1 ms: past 0.1 deg at ln(10)/10 s, 1 deg at 2 ln(10)/10 s
    and a rate of 10 /s, to the 1 ms sampling (a relative 1e-2 on the rate); a gap that stays small passes neither;
    a replay that diverged (NaN gaps) counts as past."""
    from colloc_balance.verify.checks import gap_growth

    t = np.arange(0.0, 1.0, 1e-3)
    g = gap_growth(t, 0.01 * np.exp(10 * t))
    assert g["past_0.1_deg_s"] == pytest.approx(np.log(10) / 10, abs=1e-3)
    assert g["past_1_deg_s"] == pytest.approx(np.log(100) / 10, abs=1e-3)
    assert g["growth_rate_1_s"] == pytest.approx(10.0, rel=1e-2)
    assert gap_growth(t, np.full_like(t, 0.05)) == {"past_0.1_deg_s": None, "past_1_deg_s": None,
                                                    "growth_rate_1_s": None}
    nan = np.where(t < 0.5, 0.2, np.nan)
    g = gap_growth(t, nan)
    assert g["past_0.1_deg_s"] == 0.0 and g["past_1_deg_s"] == pytest.approx(0.5) and g["growth_rate_1_s"] > 0


def test_a_replay_meeting_singular_dynamics_fails_with_a_message():
    """Every replay integrates through ``integrate.radau``: dynamics that cannot be solved on the way (a singular
    matrix) end the integration as a failure with a message, not as an exception out of the case."""
    from colloc_balance.verify.integrate import radau

    def rhs(t, y):
        if t > 0.5:
            np.linalg.solve(np.zeros((2, 2)), np.ones(2))
        return -y

    res = radau(rhs, (0.0, 1.0), np.ones(2), rtol=1e-6, atol=1e-8)
    assert not res.success and "singular" in res.message
    ok = radau(lambda t, y: -y, (0.0, 1.0), np.ones(2), rtol=1e-8, atol=1e-10)
    assert ok.success and np.allclose(ok.y[:, -1], np.exp(-1.0), rtol=1e-6)
    nan = radau(lambda t, y: -y, (0.0, 1.0), np.ones(2), jac=lambda t, y: np.full((2, 2), np.nan), rtol=1e-6,
                atol=1e-8)  # a non-finite Jacobian reaches the implicit step's solve (seen: a per-interval check)
    assert not nan.success and "not finite" in nan.message
    with pytest.raises(ValueError, match="shape"):  # any other error is the code's, and is raised
        radau(lambda t, y: np.ones(3) if t > 0.5 else -y, (0.0, 1.0), np.ones(2), rtol=1e-6, atol=1e-8)


def test_an_interval_that_cannot_be_integrated_is_counted_not_dropped():
    from types import SimpleNamespace

    from colloc_balance.output.summary import _per_interval_summary

    checks = SimpleNamespace(interval_errors_deg=np.array([0.01, np.nan, 0.2]), law_interval_errors_deg=None)
    assert _per_interval_summary(None, checks) == {"max_joint_error_deg": 0.2, "failed_intervals": 1}
    checks.interval_errors_deg = np.array([np.nan, np.nan])
    out = _per_interval_summary(None, checks)
    assert np.isnan(out["max_joint_error_deg"]) and out["failed_intervals"] == 2
