"""Delayed feedback: the delay map, the ramp, the method-of-steps replay against analytic solutions, a delayed PD
controller optimised by collocation on a linearised inverted pendulum (its stable gain region is known), and
the problem-file block."""
from __future__ import annotations

import math

from pathlib import Path

import casadi as ca
import numpy as np
import pytest
import yaml

from colloc_balance.problem.problem_file import load_problem
from colloc_balance.problem.sections import ProblemFileError
from colloc_balance.studies.sweep_file import load_sweep
from colloc_balance.transcription.feedback import delay_weights, ramp
from colloc_balance.transcription.schemes import SCHEMES
from colloc_balance.verify.policy import integrate_delayed

ROOT = Path(__file__).resolve().parent.parent
#: a delayed-feedback control block on an open-loop case file: the law sets the excitation at every point, so the
#: excitations are the free ones, not the default spline
FEEDBACK = {"control.mode": "delayed_feedback", "excitation.parameterisation": "mesh"}


def test_delay_weights_are_exact_for_the_schemes_polynomials():
    nodes = np.array([0.0, 0.1, 0.25, 0.3, 0.5])
    hs = SCHEMES["hermite-simpson"].point_times(nodes)
    q = np.linspace(-0.05, 0.5, 23)
    w = delay_weights("hermite-simpson", nodes, q)
    for f in (lambda t: 1 + 0 * t, lambda t: t, lambda t: 3 * t ** 2 - t):  # quadratics: exact per interval
        expect = np.where(q < 0, 0.0, f(q))
        assert np.allclose(w @ f(hs), expect, atol=1e-12)
    wt = delay_weights("trapezoidal", nodes, q)
    assert np.allclose(wt @ (2 * nodes - 1), np.where(q < 0, 0.0, 2 * q - 1), atol=1e-12)
    assert np.allclose(w[q >= 0].sum(axis=1), 1.0)  # a partition of unity where anything was sensed


def test_ramp_is_c1_non_negative_and_zero_at_standing():
    width = 0.1
    z = np.linspace(-1, 1, 2001)
    r = ramp(z, width)
    assert r.min() >= 0 and ramp(np.array(0.0), width) == 0
    assert np.allclose(r[z > width], z[z > width] - width / 2)
    zs = ca.SX.sym("z")
    d = ca.Function("d", [zs], [ca.jacobian(ramp(zs, width), zs)])
    for z0 in (0.0, width):  # continuous slope at both joints
        left, right = float(d(z0 - 1e-9)), float(d(z0 + 1e-9))
        assert abs(left - right) < 1e-7
    h = 1e-6  # the symbolic slope against a central difference, inside each piece
    for z0 in (-0.3, 0.04, 0.5):
        fd = (float(ramp(ca.DM(z0 + h), width)) - float(ramp(ca.DM(z0 - h), width))) / (2 * h)
        assert abs(fd - float(d(z0))) < 1e-6


def _analytic_delayed_decay(t: float, k: float, tau: float) -> float:
    """x' = -k x(t - tau), x = 1 for t <= 0, by the method of steps in closed form."""
    return sum((-k) ** n * (t - (n - 1) * tau) ** n / math.factorial(n)
               for n in range(int(t // tau) + 2) if t - (n - 1) * tau > 0)


def test_method_of_steps_matches_the_analytic_solution_of_a_linear_delayed_system():
    k, tau = 2.0, 0.3
    t = np.linspace(0, 2.4, 49)
    res = integrate_delayed(lambda t, y, e: np.array([e[0]]), lambda t, y, e: np.zeros((1, 1)),
                            lambda t, y, yd: np.array([y[0]]), lambda t, s: np.array([-k * s[0]]),
                            np.array([1.0]), (0.0, 2.4), tau, t, s_before=np.array([1.0]), rtol=1e-10, atol=1e-12)
    assert res.success
    exact = np.array([_analytic_delayed_decay(x, k, tau) for x in t])
    # the spline of the sensed history is the only approximation beyond the integrator's tolerance
    assert np.max(np.abs(res.y_report[0] - exact)) < 1e-7


def test_method_of_steps_reads_derivatives_of_the_sensed_signal():
    # x'' = -k x'(t - tau) (a delayed damper fed by the sensed speed): compared with a fine explicit Euler
    # integration with the exact delay line
    k, tau = 1.5, 0.2
    f = lambda t, y, e: np.array([y[1], e[0]])  # noqa: E731
    res = integrate_delayed(f, lambda t, y, e: np.array([[0.0, 1.0], [0.0, 0.0]]),
                            lambda t, y, yd: np.array([y[1]]), lambda t, s: np.array([-k * s[0]]),
                            np.array([0.0, 1.0]), (0.0, 1.0), tau, np.array([1.0]), s_before=np.array([1.0]),
                            rtol=1e-10, atol=1e-12)
    h = 1e-5
    n_d = int(round(tau / h))
    v = [1.0] * (n_d + 1)
    x = 0.0
    for _ in range(int(round(1.0 / h))):
        x += h * v[-1]
        v.append(v[-1] + h * (-k * v[-1 - n_d]))
    assert abs(res.y_report[0, 0] - x) < 1e-4 and abs(res.y_report[1, 0] - v[-1]) < 1e-4


# ---------------------------------------------------------------------------------------- inverted pendulum

A_PEND = 9.81 / 1.0  # g / l (1/s^2)
TAU = 0.1


def pd_stable(kp: float, kd: float, a: float = A_PEND, tau: float = TAU) -> bool:
    """theta'' = a theta - kp theta(t - tau) - kd theta'(t - tau) is asymptotically stable iff kp > a and the
    point lies left of the D-subdivision curve kp = (w^2 + a) cos(w tau), kd = (w^2 + a) sin(w tau) / w at the
    first w with that kd (Stepan, Retarded dynamical systems, 1989)."""
    if kp <= a:
        return False
    w = np.linspace(1e-6, math.pi / tau, 200001)
    kd_w = (w ** 2 + a) * np.sin(w * tau) / w
    crossing = np.flatnonzero(kd_w >= kd)
    if len(crossing) == 0 or kd <= a * tau:
        return False
    w0 = w[crossing[0]]
    return kp < (w0 ** 2 + a) * math.cos(w0 * tau)


def _optimise_pd(n: int = 60, t_end: float = 3.0, theta0: float = 0.05):
    """Collocate the pendulum (Hermite-Simpson, the product's delay map) with u at each node = the delayed PD law
    of the states at t - tau; minimise the integral of theta^2 + 0.01 u^2 over the PD gains and trajectory."""
    nodes = np.linspace(0.0, t_end, n + 1)
    scheme = SCHEMES["hermite-simpson"]
    pts = scheme.point_times(nodes)
    wmap = delay_weights("hermite-simpson", nodes, nodes - TAU)
    before = (nodes - TAU) < 0  # the history: held at theta0, at rest
    X = ca.MX.sym("X", 2, len(pts))
    gains = ca.MX.sym("k", 2)
    delayed = ca.mtimes(X, ca.DM(wmap.T)) + ca.DM(np.vstack([theta0 * before, 0 * before]))
    u_nodes = -gains[0] * delayed[0, :] - gains[1] * delayed[1, :]
    u = scheme.midpoint_average(u_nodes)
    xdot = ca.vertcat(X[1, :], A_PEND * X[0, :] + u)
    wq = scheme.quadrature_weights(nodes, 0.0, t_end)
    cost = ca.dot(ca.DM(wq), (X[0, :] ** 2 + 0.01 * u ** 2).T)
    g = ca.vertcat(scheme.defects(X, xdot, np.diff(nodes)), X[:, 0] - ca.DM([theta0, 0.0]))
    w = ca.vertcat(ca.vec(X), gains)
    lbx = np.r_[np.full(X.numel(), -1.0), 0.0, 0.0]
    ubx = np.r_[np.full(X.numel(), 1.0), 100.0, 30.0]
    solver = ca.nlpsol("pd", "ipopt", {"x": w, "f": cost, "g": g}, {"ipopt.print_level": 0, "print_time": False})
    x0 = np.r_[np.tile([theta0, 0.0], len(pts)), 15.0, 3.0]
    res = solver(x0=x0, lbx=lbx, ubx=ubx, lbg=0, ubg=0)
    assert solver.stats()["success"]
    sol = np.array(res["x"]).ravel()
    return pts, sol[:-2].reshape(len(pts), 2).T, sol[-2:]


def test_optimised_delayed_pd_gains_are_stabilising_and_the_replay_matches_the_collocation():
    pts, x, (kp, kd) = _optimise_pd()
    assert pd_stable(kp, kd), (kp, kd)
    assert not pd_stable(kp, 0.0) and not pd_stable(0.5 * A_PEND, kd)  # the test can fail: both gains matter
    theta0 = 0.05
    res = integrate_delayed(lambda t, y, e: np.array([y[1], A_PEND * y[0] + e[0]]),
                            lambda t, y, e: np.array([[0.0, 1.0], [A_PEND, 0.0]]),
                            lambda t, y, yd: y.copy(), lambda t, s: np.array([-kp * s[0] - kd * s[1]]),
                            np.array([theta0, 0.0]), (0.0, pts[-1]), TAU, pts, s_before=np.array([theta0, 0.0]),
                            rtol=1e-9, atol=1e-11)
    assert res.success
    # 60 intervals of 50 ms: the collocation holds u linear between nodes, the replay the law itself; the gap is
    # the transcription's error (a few 1e-4 of the 0.05 rad push)
    assert np.max(np.abs(res.y_report[0] - x[0])) < 1e-3
    assert abs(res.y_report[0, -1]) < 0.1 * theta0  # and it decays


# ---------------------------------------------------------------------------------------- problem files

def test_feedback_problem_files_load_with_the_weights_of_their_open_loop_case():
    repo = ROOT
    for case in ("set1_com", "set2_cond4", "set3_high_cond7"):
        fb = load_problem(repo / "problems" / "feedback" / f"{case}.yaml")
        ol = load_problem(repo / "problems" / f"{case}.yaml")
        assert fb.control.feedback and not ol.control.feedback
        assert fb.weights == ol.weights and fb.case == f"{case}_feedback"
        assert fb.control.delay_s(fb.delay.duration_s) == pytest.approx(0.1)
    assert ol.config_hash() != load_problem(repo / "problems" / "feedback" / "set3_high_cond7.yaml").config_hash()
    law = yaml.safe_load((repo / "problems" / "feedback" / "law.yaml").read_text())["control"]
    for c in load_sweep(repo / "problems" / "feedback" / "table2.yaml"):  # all 23 share law.yaml's law
        assert c.problem.control.gain_signals == tuple(law["gain_signals"]), c.problem.case
        assert c.problem.control.standing_law is not None and c.problem.end_constraint_fraction == 0.8
        assert c.problem.control.rectification_width == law["rectification_width"] == 1.0, c.problem.case
    ff = load_problem(repo / "problems" / "feedback" / "set1_com_feedforward.yaml")
    base = load_problem(repo / "problems" / "feedback" / "set1_com.yaml")
    assert ff.control.has_feedforward and ff.control.signals == base.control.signals and ff.weights == base.weights


@pytest.mark.parametrize("override, key", [
    ({"control.mode": "closed"}, "control.mode"),
    ({**FEEDBACK, "control.signals": ["com_jerk"]}, "control.signals"),
    ({**FEEDBACK, "control.gains": "synergies"}, "control.synergies"),
    ({**FEEDBACK, "excitation.parameterisation": "spline"}, "excitation.parameterisation"),
    ({**FEEDBACK, "delay.excitation": "free_constant"}, "delay.excitation"),
    ({"control.signals": ["com_velocity"]}, "control.signals"),
    ({**FEEDBACK, "control.feedback_delay_s": -0.1}, "control.feedback_delay_s"),
    ({**FEEDBACK, "control.rectification": "relu"}, "control.rectification"),
    ({**FEEDBACK, "control.rectification": "none", "control.rectification_width": 0.2},
     "control.rectification_width"),
    ({"delay.standing_min_activation": 0.005}, "delay.standing_min_activation"),  # below the activation bound
    ({"delay.standing_min_activation": 1.0}, "delay.standing_min_activation"),    # at the upper bound
    ({"delay.standing_min_activation": 0.1, "delay.excitation": "free_constant"}, "delay.standing_min_activation"),
])
def test_bad_control_blocks_name_the_key(override, key):
    with pytest.raises(ProblemFileError) as err:
        load_problem(ROOT / "problems" / "set1_com.yaml", override)
    assert err.value.key == key and "set1_com.yaml" in str(err.value)


def test_the_linear_law_is_signed_and_acts_at_standing_where_the_ramp_law_is_flat():
    from dataclasses import replace

    from colloc_balance.problem.control import Control
    from colloc_balance.transcription.feedback import FeedbackLaw

    base = Control(mode="delayed_feedback", signals=("com_velocity", "trunk_angle"))
    e_stand = np.array([0.05, 0.2])
    laws = {r: FeedbackLaw(replace(base, rectification=r), 0.1, 2, e_stand, 0.0, np.zeros(3), np.eye(3))
            for r in ("ramp", "none")}
    assert laws["none"].n_gains == 4 and laws["ramp"].n_gains == 8  # one signed gain per muscle and signal
    assert replace(base, rectification="none").directions() == ["com_velocity", "trunk_angle"]
    lo, hi = laws["none"].gain_bounds()
    assert np.all(lo == -base.max_gain) and np.all(hi == base.max_gain)
    rng = np.random.default_rng(3)
    g = {"none": rng.uniform(-2, 2, 4), "ramp": rng.uniform(0, 2, 8)}
    z = rng.normal(0, 1, (2, 3))
    K = laws["none"].gain_matrix(g["none"])
    assert np.allclose(laws["none"].excitation_from_sensed(g["none"], z), e_stand[:, None] + K @ z, atol=1e-14)
    assert np.any(laws["none"].excitation_from_sensed(g["none"], z) < e_stand[:, None])  # below standing
    # the slope at quiet standing (z = 0), by central differences: the ramp's is 0, the linear law's is K
    h = 1e-7
    for r in ("ramp", "none"):
        slope = laws[r].slope_at_standing(g[r])
        assert np.allclose(slope, K if r == "none" else 0.0)
        for j in range(2):
            dz = np.zeros((2, 3)); dz[j] = h
            d = (laws[r].excitation_from_sensed(g[r], dz) - laws[r].excitation_from_sensed(g[r], -dz))[:, 0] / (2 * h)
            assert np.allclose(d, slope[:, j], atol=1e-6), (r, j)


def test_gains_csv_names_each_column_with_its_unit():
    from colloc_balance.output.feedback_figures import gains_csv_header

    assert gains_csv_header(["com_velocity+", "com_acceleration-", "trunk_angle+"]) == [
        "muscle", "com_velocity+_per_scale", "com_acceleration-_per_scale", "trunk_angle+_per_scale",
        "com_velocity+_per_cm_per_s", "com_acceleration-_per_cm_per_s2", "trunk_angle+_per_deg"]
    assert gains_csv_header(["com_displacement", "trunk_velocity"])[3:] == ["com_displacement_per_cm",
                                                                             "trunk_velocity_per_deg_per_s"]


def test_the_start_fit_recovers_signed_gains_of_a_linear_law():
    from colloc_balance.problem.control import Control
    from colloc_balance.solver.feedback_start import fitted_gains
    from colloc_balance.transcription.feedback import FeedbackLaw

    c = Control(mode="delayed_feedback", signals=("com_velocity", "trunk_angle"), rectification="none")
    n_pts = 40
    law = FeedbackLaw(c, 0.1, 3, np.array([0.05, 0.2, 0.1]), 0.0, np.zeros(n_pts), np.eye(n_pts))
    rng = np.random.default_rng(6)
    signals = rng.normal(0, 1, (5, n_pts))  # x cm, xdot cm/s, xddot cm/s^2, theta rad, omega rad/s
    k = rng.uniform(-3, 3, law.n_gains)
    e = law.excitation(k, signals)
    assert np.any(e < law.e_stand[:, None])  # the target goes below standing: a ramp fit could not follow
    assert np.allclose(fitted_gains(law, signals, e), k, atol=1e-8)


def test_directions_a_trajectory_never_senses_are_reported_inactive():
    from colloc_balance.output.feedback_figures import active_directions
    from colloc_balance.problem.control import Control
    from colloc_balance.transcription.feedback import FeedbackLaw

    c = Control(mode="delayed_feedback", signals=("com_velocity", "trunk_angle"))
    law = FeedbackLaw(c, 0.1, 2, np.array([0.05, 0.2]), 0.0, np.zeros(4), np.eye(4))
    signals = np.zeros((5, 4))
    signals[1] = [0.0, 2.0, 5.0, 1.0]  # CoM velocity only ever forward (cm/s); trunk still
    assert active_directions(law, signals).tolist() == [True, False, False, False]
    signals[3] = [0.0, -0.01, 0.02, 0.0]  # the trunk both ways (rad)
    assert active_directions(law, signals).tolist() == [True, False, True, True]


def test_the_signed_synergy_fit_factorises_signed_gains():
    from colloc_balance.solver.feedback_start import _semi_nmf

    rng = np.random.default_rng(4)
    w, h = rng.uniform(0, 1, (12, 2)), rng.normal(0, 1, (2, 5))
    v = _semi_nmf(w @ h, 2, 10.0)
    w2, h2 = v[:24].reshape(12, 2, order="F"), v[24:].reshape(2, 5, order="F")
    assert w2.min() >= 0 and w2.max() <= 1 + 1e-12
    assert np.allclose(w2 @ h2, w @ h, atol=1e-6)  # an exact rank-2 product is recovered


# ---------------------------------------------------------------------------------------- small solves

#: set1_trunk's weights under a law of the five task signals alone (no standing law): the small feedback problem
#: the tests build on (the shipped problems/feedback/ cases add a standing law of the joints; law.yaml).
OPEN_TRUNK = ROOT / "problems" / "set1_trunk.yaml"
TASK_SIGNALS = ["com_displacement", "com_velocity", "com_acceleration", "trunk_angle", "trunk_velocity"]
TASK_LAW = {**FEEDBACK, "control.signals": TASK_SIGNALS}

SMALL = {**FEEDBACK, "control.signals": ["com_velocity", "trunk_angle"],
         "mesh.convergence.enabled": False, "mesh.intervals": 6, "solver.print_level": 0}


def _law_residual_and_bounds(sol) -> tuple[float, float, float]:
    """(largest |E - law| at the law's nodes, lowest and highest node excitation after the delay)."""
    from colloc_balance.transcription.feedback import solution_source

    ocp = sol.ocp
    law = ocp.feedback
    e_law = law.excitation(np.asarray(ocp.layout.gains(sol.w)), solution_source(sol))
    cols = ocp.scheme.node_columns(len(ocp.nodes))[ocp.nodes > ocp.nodes[0] + ocp.problem.delay.duration_s + 1e-12]
    e = sol.excitations[:, cols]
    return float(np.max(np.abs(e - e_law))), float(e.min()), float(e.max())


def _replayed_law_at_nodes(sol) -> np.ndarray:
    """The replay's law (``policy_control``) fed the collocation's own delayed source rows, at the law's nodes
    (muscles x nodes): equal to the collocated excitations when the replay reads what the NLP reads."""
    from colloc_balance.transcription.feedback import solution_source
    from colloc_balance.verify.policy import policy_control

    law = sol.ocp.feedback
    src = solution_source(sol) @ law.delay_map.T
    control = policy_control(sol)
    return np.column_stack([control(t, src[:, i]) for i, t in enumerate(law.node_times_s)])


def test_a_small_feedback_solve_holds_the_law_inside_the_bounds_and_replays_the_policy():
    from colloc_balance.solver.ipopt import solve_on_mesh
    from colloc_balance.verify.policy import policy_replay

    problem = load_problem(ROOT / "problems" / "set1_trunk.yaml", SMALL)
    sol = solve_on_mesh(problem)
    assert sol.success, sol.status
    gains = np.asarray(sol.ocp.layout.gains(sol.w))
    assert gains.size == 46 * 4 and gains.min() >= -1e-8 and np.max(gains) > 1e-3  # a law, not quiet standing
    residual, lo, hi = _law_residual_and_bounds(sol)
    bounds = problem.bounds.activation
    assert residual < 1e-6  # the excitations are the law (Ipopt's constraint tolerance)
    assert lo >= bounds[0] - 1e-8 and hi <= bounds[1] + 1e-8
    # the replay's law is the transcription's: fed the collocation's own delayed signals, it gives its excitations
    e_replay = _replayed_law_at_nodes(sol)
    cols = sol.ocp.scheme.node_columns(len(sol.ocp.nodes))[sol.ocp.nodes > 0.1 + 1e-12]
    assert np.max(np.abs(e_replay - sol.excitations[:, cols])) < 1e-6
    stab = policy_replay(sol)
    assert stab.max_correction == 0.0 and np.all(stab.correction == 0.0)  # nothing is added to the law
    # up to the delay end (quiet standing in both) the replay follows the collocation; after it, a law fitted
    # on 6 intervals may or may not hold the body up in continuous time (it fell after ~0.4 s on one build and
    # holds on another), and the replay reports either honestly: a complete, finite run, or where it stopped
    early = sol.times <= 0.1 + 1e-9
    assert np.nanmax(stab.policy.gap_deg[early]) < 0.5
    if stab.tracking.success:
        assert np.all(np.isfinite(stab.states)) and np.all(np.isfinite(stab.policy.gap_deg))
    else:
        assert stab.tracking.message.startswith(("integration failed at t =", "diverged at t ="))
        assert np.isnan(stab.states[0, -1])


def test_a_family_of_two_profiles_shares_exactly_one_set_of_gains(tmp_path):
    """The stacked NLP has one gain block, both profiles read it, and its composed exact derivatives agree with
    finite differences in the gain directions (a few Ipopt iterations: the full family solve takes minutes)."""
    import yaml

    from colloc_balance.solver.family_nlp import FamilySolver
    from colloc_balance.transcription.ocp import build_ocp

    doc = {"extends": str(ROOT / "problems" / "set1_trunk.yaml"), "case": "fam",
           "perturbations": [{"name": "slow", "peak_acceleration_g": 0.3, "peak_velocity_cm_s": 30.0},
                             {"name": "fast", "peak_acceleration_g": 0.4, "peak_velocity_cm_s": 40.0}]}
    f = tmp_path / "fam.yaml"
    f.write_text(yaml.safe_dump(doc))
    problem = load_problem(f, {**SMALL, "solver.max_iterations": 3})
    problems = [problem.profile(i) for i in range(2)]
    assert [p.case for p in problems] == ["fam_slow", "fam_fast"]
    assert problems[0].perturbation.peak_velocity_m_s == pytest.approx(0.30)
    ocps = [build_ocp(p) for p in problems]
    fam = FamilySolver(ocps, print_level=0)
    n_g = ocps[0].layout.n_gains
    assert len(fam.w0) == sum(o.layout.size for o in ocps) - n_g  # one gain block, not two
    sols = fam.solve(problems)
    g0, g1 = (np.asarray(s.ocp.layout.gains(s.w)) for s in sols)
    assert np.array_equal(g0, g1) and not np.allclose(sols[0].states, sols[1].states)
    # the stacked constraints' Jacobian in the gain columns against central differences
    W = fam.stack([s.w for s in sols])
    p = ocps[0].parameters(problems[0])
    jac = fam._solver.get_function("nlp_jac_g")
    J = np.array(jac(W, p)[1].full())
    g_fn = fam._solver.get_function("nlp_g")
    for k in (len(W) - n_g, len(W) - 1, len(W) - n_g // 2):
        e = np.zeros(len(W))
        e[k] = 1e-6
        fd = (np.array(g_fn(W + e, p)).ravel() - np.array(g_fn(W - e, p)).ravel()) / 2e-6
        assert np.max(np.abs(fd - J[:, k])) < 1e-5 * max(1.0, np.max(np.abs(fd)))
    rows_a = len(ocps[0].lbg)
    assert np.any(J[:rows_a, len(W) - n_g:] != 0) and np.any(J[rows_a:, len(W) - n_g:] != 0)  # both read them


def test_robustness_profiles_vary_one_peak_at_a_time_and_report_what_cannot_be_driven():
    from colloc_balance.problem import perturbation as pert
    from colloc_balance.verify.robustness import variant_profiles

    base = load_problem(ROOT / "problems" / "set1_com.yaml").perturbation  # 0.4 g, 35 cm/s, 10 cm
    out = dict(variant_profiles(base, 0.2))
    assert list(out) == ["acceleration -20 %", "acceleration +20 %", "velocity -20 %", "velocity +20 %"]
    assert out["acceleration +20 %"].peak_acceleration_m_s2 == pytest.approx(1.2 * base.peak_acceleration_m_s2)
    assert out["acceleration +20 %"].peak_velocity_m_s == base.peak_velocity_m_s
    assert out["velocity -20 %"].peak_velocity_m_s == pytest.approx(0.8 * base.peak_velocity_m_s)
    assert all(p.displacement_m == base.displacement_m for p in out.values())
    slow = pert.RampHold(0.3 * pert.G0, 0.35, 0.1, 0.0, -1.0)  # -20 % acceleration cannot reach 10 cm at 35 cm/s
    assert isinstance(dict(variant_profiles(slow, 0.2))["acceleration -20 %"], pert.PerturbationError)


def test_a_feedforward_term_is_added_to_the_law_priced_by_its_own_effort_and_replayed():
    """feedforward: free: E = law + f at the nodes, the feedforward effort term is weight x k_mu x s_mu x S[sum f^2]
    on the scheme's quadrature, the replay adds the same f, the contributions add up to E; the start from the
    open-loop optimum is that optimum itself (feasible, and at weight 0 the same objective)."""
    from colloc_balance.output.feedback_figures import contributions, part_names
    from colloc_balance.problem import cost as cost_mod
    from colloc_balance.solver.feedback_start import open_loop_problem, start_from_open_loop
    from colloc_balance.solver.ipopt import solve_on_mesh
    from colloc_balance.transcription.ocp import build_ocp

    ff = {**SMALL, "control.feedforward": "free", "control.feedforward_weight": 2.0}
    problem = load_problem(ROOT / "problems" / "set1_trunk.yaml", ff)
    ol = solve_on_mesh(open_loop_problem(problem))
    assert ol.success
    # the start: the open-loop trajectory, the feedforward taking what the fitted law leaves. Feasible exactly with
    # the law at the nodes only: at every point (the default) the midpoints follow the law plus the feedforward's
    # average, which is the open loop's midpoint excitation only up to the law's curvature between the nodes
    ocp0 = build_ocp(load_problem(ROOT / "problems" / "set1_trunk.yaml", {**ff, "control.feedforward_weight": 0.0,
                                                                           "control.law_points": "nodes"}))
    w0 = start_from_open_loop(ocp0, ol)
    fg = ca.Function("fg", [ocp0.nlp["x"], ocp0.nlp["p"]], [ocp0.nlp["f"], ocp0.nlp["g"]])
    f0, g0 = (np.array(v).ravel() for v in fg(w0, ocp0.parameters()))
    violation = np.maximum(ocp0.lbg - g0, 0) + np.maximum(g0 - ocp0.ubg, 0)
    assert np.max(violation) < 1e-6  # the open loop's own feasibility (Ipopt's tolerance)
    assert f0[0] == pytest.approx(ol.objective, rel=1e-9)

    from types import SimpleNamespace

    from colloc_balance.solver.ipopt import Solver

    ocp = build_ocp(problem)
    start = SimpleNamespace(w=start_from_open_loop(ocp, ol))  # the start the solver itself would build
    sol = Solver(ocp, print_level=0).solve(problem, start)
    assert sol.success, sol.status
    law = ocp.feedback
    f = np.asarray(ocp.layout.feedforward(sol.w))
    assert f.shape == (law.n_e, len(law.node_times_s)) and np.max(np.abs(f)) > 1e-3
    sig = np.vstack([sol.signals[k] for k in cost_mod.SIGNALS[:5]])
    cols = ocp.scheme.node_columns(len(ocp.nodes))[ocp.nodes > 0.1 + 1e-12]
    e_nodes = sol.excitations[:, cols]
    assert np.max(np.abs(e_nodes - law.excitation(np.asarray(ocp.layout.gains(sol.w)), sig) - f)) < 1e-6
    # the term by hand: f at the points as the scheme holds excitations (midpoint average), the quadrature
    n_delay = int(np.sum(ocp.nodes <= 0.1 + 1e-12))
    f_nodes = np.hstack([np.zeros((law.n_e, n_delay)), f])
    f_pts = np.array(ocp.scheme.midpoint_average(ca.DM(f_nodes)))
    p = dict(zip(cost_mod.PARAMETER_NAMES, ocp.parameters()))
    expect = 2.0 * p["k_mu"] * p["s_mu"] / cost_mod.SAMPLE_PERIOD_S * float(np.sum(f_pts ** 2, axis=0) @ ocp.quad_window_s)
    assert sol.terms["feedforward"] == pytest.approx(expect, rel=1e-9)
    assert sum(sol.terms.values()) == pytest.approx(sol.objective, rel=1e-9)
    # the replay's control adds the same feedforward; the reported parts add up to the excitation
    assert np.max(np.abs(_replayed_law_at_nodes(sol) - e_nodes)) < 1e-6
    _, parts = contributions(sol)
    assert part_names(sol)[-1] == "feedforward"
    assert np.max(np.abs(law.e_stand[:, None] + parts.sum(axis=1) - e_nodes)) < 1e-6


def test_feedforward_keys_are_checked():
    bad = [({**FEEDBACK, "control.feedforward": "yes"}, "control.feedforward"),
           ({**FEEDBACK, "control.feedforward_weight": 1.0}, "control.feedforward_weight"),
           ({**FEEDBACK, "control.feedforward": "free", "control.feedforward_weight": -1},
            "control.feedforward_weight")]
    for overrides, key in bad:
        with pytest.raises(ProblemFileError) as err:
            load_problem(ROOT / "problems" / "set1_com.yaml", overrides)
        assert err.value.key == key and "set1_com.yaml" in str(err.value)


def test_a_family_starts_as_its_control_start_asks_with_one_fit_of_the_gains_to_every_profile(tmp_path):
    """``control.start: open_loop_fit`` (the default) in a family: every profile starts from its own open-loop
    optimum, and the shared gains are one non-negative least-squares fit to all the profiles' optima at once (not
    the first profile's fit, not the default guess)."""
    import yaml

    from colloc_balance.solver.family_nlp import family_starts
    from colloc_balance.solver.feedback_start import fitted_gains, open_loop_fit_data, shared_fitted_gains
    from colloc_balance.solver.ipopt import open_loop_optimum
    from colloc_balance.transcription.ocp import build_ocp

    doc = {"extends": str(ROOT / "problems" / "set1_trunk.yaml"), "case": "fam",
           "perturbations": [{"name": "slow", "peak_acceleration_g": 0.2, "peak_velocity_cm_s": 25.0},
                             {"name": "fast", "peak_acceleration_g": 0.4, "peak_velocity_cm_s": 40.0}]}
    f = tmp_path / "fam.yaml"
    f.write_text(yaml.safe_dump(doc))
    problem = load_problem(f, SMALL)
    problems = [problem.profile(i) for i in range(2)]
    ocps = [build_ocp(p) for p in problems]
    starts, records, wall = family_starts(ocps, problems, log=lambda *a: None)
    g0, g1 = (np.asarray(o.layout.gains(v)) for o, v in zip(ocps, starts))
    np.testing.assert_array_equal(g0, g1)
    opens = [open_loop_optimum(p) for p in problems]
    data = [open_loop_fit_data(ol) for ol in opens]
    law = ocps[0].feedback
    lay = ocps[0].layout
    np.testing.assert_array_equal(g0, np.clip(shared_fitted_gains(law, data), lay.gains(ocps[0].lbw),
                                              lay.gains(ocps[0].ubw)))
    own = [fitted_gains(law, *d) for d in data]
    assert not np.allclose(own[0], own[1]) and not np.allclose(g0, own[0])  # one fit to both, not the first's
    for o, v, ol in zip(ocps, starts, opens):  # each profile on its own open-loop trajectory
        x_start = np.asarray(o.layout.split(v)[0])
        x_open = np.asarray(ol.ocp.layout.split(ol.w)[0])
        np.testing.assert_allclose(x_start, np.clip(x_open, *(np.asarray(o.layout.split(b)[0]) for b in (o.lbw, o.ubw))))
    assert all(r["open_loop_status"] == "Solve_Succeeded" for r in records) and wall > 0


def test_a_family_member_can_start_off_balance_on_a_still_platform(tmp_path):
    """A family entry of another perturbation type replaces the base profile (``type: none``: the platform stands
    still) and ``start_offset_deg`` starts that member leaning: its first state is quiet standing plus the offset,
    every other member starts from quiet standing, and the offset enters the member's configuration hash."""
    import yaml

    from colloc_balance.problem import perturbation as pert
    from colloc_balance.transcription.ocp import build_ocp

    doc = {"extends": str(OPEN_TRUNK), "case": "fam",
           "control": {"mode": "delayed_feedback", "signals": TASK_SIGNALS}, "excitation": {"parameterisation": "mesh"},
           "perturbations": [{"name": "ramp"},
                             {"name": "lean", "type": "none", "start_offset_deg": {"ankle_dorsiflexion": 2.0}}]}
    f = tmp_path / "fam.yaml"
    f.write_text(yaml.safe_dump(doc))
    problem = load_problem(f, {"mesh.intervals": 4, "mesh.convergence.enabled": False})
    ramp, lean = problem.profile(0), problem.profile(1)
    assert isinstance(ramp.perturbation, pert.RampHold) and isinstance(lean.perturbation, pert.Still)
    assert ramp.start_offset_rad == {} and lean.start_offset_rad == {"ankle_dorsiflexion": pytest.approx(math.radians(2))}
    assert ramp.config_hash() != lean.config_hash()
    o_ramp, o_lean = build_ocp(ramp), build_ocp(lean)
    x_ramp, x_lean = (np.asarray(o.layout.split(o.lbw)[0]) for o in (o_ramp, o_lean))
    i = list(o_lean.model.coordinates).index("ankle_dorsiflexion")
    assert x_lean[i, 0] - x_ramp[i, 0] == pytest.approx(math.radians(2.0), abs=1e-12)
    assert np.array_equal(np.delete(x_lean[:, 0], i), np.delete(x_ramp[:, 0], i))  # at rest, muscles as standing
    assert np.array_equal(o_lean.layout.split(o_lean.ubw)[0][:, 0], x_lean[:, 0])  # fixed, not free
    assert np.all(o_lean.platform == 0.0) and np.max(np.abs(o_ramp.platform)) > 0.1


def test_start_offsets_and_a_still_platform_are_checked():
    bad = [({"start_offset_deg": {"elbow": 1.0}}, "start_offset_deg.elbow"),
           ({"start_offset_deg": {"ankle_dorsiflexion": 45.0}}, "start_offset_deg.ankle_dorsiflexion"),
           ({"start_offset_deg": 2.0}, "start_offset_deg"),
           ({"perturbation.type": "none"}, "perturbation.displacement_cm")]  # the motion keys of base.yaml
    for overrides, key in bad:
        with pytest.raises(ProblemFileError) as err:
            load_problem(ROOT / "problems" / "set1_com.yaml", overrides)
        assert err.value.key == key and "set1_com.yaml" in str(err.value)
    with pytest.raises(ProblemFileError) as err:
        load_problem(ROOT / "problems" / "3d" / "set1_com.yaml", {"start_offset_deg": {"knee_angle_r": 1.0}})
    assert err.value.key == "start_offset_deg" and "sagittal" in str(err.value)
    still = load_problem(ROOT / "problems" / "set1_trunk.yaml", {"perturbation": {"type": "none"},
                                                                 "start_offset_deg": {"hip_flexion": -3.0}})
    assert still.start_offset_rad == {"hip_flexion": pytest.approx(math.radians(-3.0))}


def test_standing_stability_is_the_largest_eigenvalue_of_the_standing_linearisation():
    """The growth rate of quiet standing equals the largest real eigenvalue of a central-difference Jacobian
    of the explicit dynamics at the standing state (an independent path to the same number), and the
    critical delays are the classical sqrt(2)/lambda (PD) and 2/lambda (PDA)."""
    from colloc_balance.transcription.ocp import build_ocp
    from colloc_balance.verify.policy import standing_stability
    from colloc_balance.verify.simulate import explicit_dynamics, numeric

    problem = load_problem(OPEN_TRUNK, {**TASK_LAW, "mesh.convergence.enabled": False}).with_intervals(4)
    ocp = build_ocp(problem)
    st = standing_stability(ocp, 0.1)
    f = numeric(explicit_dynamics(ocp)[0])
    s = ocp.standing
    y0 = np.concatenate([s.posture_rad, np.zeros(ocp.model.n_q), s.activation, s.tendon_force_n])
    plat = np.array([ocp.platform[0, 0], 0.0, 0.0])
    assert np.max(np.abs(f(y0, s.activation, plat)[0])) < 1e-6  # an equilibrium: the linearisation is about rest
    # steps of 1e-6 relative (states span rad, rad/s, activations, tendon forces in N): truncation ~1e-12,
    # round-off ~1e-10 relative of the largest derivative; the eigenvalue agrees to 1e-4 /s
    steps = 1e-6 * np.maximum(1.0, np.abs(y0))
    a = np.column_stack([(f(y0 + d, s.activation, plat)[0].copy() - f(y0 - d, s.activation, plat)[0].copy()) / (2 * h)
                         for d, h in ((np.eye(len(y0))[i] * steps[i], steps[i]) for i in range(len(y0)))])
    lam = float(np.max(np.linalg.eigvals(a).real))
    assert st["growth_rate_1_s"] == pytest.approx(lam, abs=1e-4)
    assert lam > 1.0  # quiet standing is unstable under its own excitations
    assert st["pd_critical_delay_s"] == pytest.approx(math.sqrt(2) / lam, rel=1e-5)
    assert st["pda_critical_delay_s"] == pytest.approx(2 / lam, rel=1e-5)
    assert st["delay_beyond_pd_limit"] == (0.1 > math.sqrt(2) / lam)
    assert max(st["mode"].values()) == pytest.approx(1.0)
    # what the law's signals see of each unstable mode, against central differences of the sensed signals
    # along the mode (the state moved by 1 deg of its largest coordinate, its rate y' = A y on that mode)
    from colloc_balance.verify.policy import sense_function

    modes = st["unstable_modes"]
    assert modes[0]["growth_rate_1_s"] == pytest.approx(lam, abs=1e-4) and all(m["growth_rate_1_s"] > 0 for m in modes)
    w, v = np.linalg.eig(a)
    sense = sense_function(ocp)
    for m in modes:
        i = int(np.argmin(np.abs(w - m["growth_rate_1_s"])))
        n_q = ocp.model.n_q
        vec = v[:, i].real / v[:n_q, i].real[np.argmax(np.abs(v[:n_q, i]))] * math.radians(1.0)
        z = [ocp.feedback.sense_scaled(np.array(sense(y0 + e * vec, e * w[i].real * vec, plat)))[:, 0] for e in (1e-4, -1e-4)]
        fd = np.abs((z[0] - z[1]) / 2e-4)
        np.testing.assert_allclose([m["sensed_scales_per_deg"][sg] for sg in ocp.feedback.control.signals], fd,
                                   rtol=1e-4, atol=1e-9)
    # measured: the fast knee-buckling mode moves the sensed signals ~25x less per degree than the slow ankle mode
    knee, ankle = modes[0], max(modes, key=lambda m: m["mode"]["ankle_dorsiflexion"])
    assert knee["largest_coordinate"] == "knee_flexion" and ankle["largest_coordinate"] == "ankle_dorsiflexion"
    assert max(knee["sensed_scales_per_deg"].values()) < 0.1 * max(ankle["sensed_scales_per_deg"].values())


def test_standing_co_contraction_raises_every_activation_and_slows_the_standing_instability():
    """delay.standing_min_activation solves quiet standing with every activation at least that high: still an
    equilibrium of the same posture (the balance is the muscles' net moments), every activation on or above the
    floor, and the posture stiffer: its growth rate falls (measured 17.75 /s at the 0.01 bound, 11.46 /s at
    0.1; a margin of 2 /s keeps the test about the direction, not the digits)."""
    from colloc_balance.transcription.ocp import build_ocp
    from colloc_balance.verify.policy import standing_stability
    from colloc_balance.verify.simulate import explicit_dynamics, numeric

    f_ = OPEN_TRUNK
    base = build_ocp(load_problem(f_, {**TASK_LAW, "mesh.convergence.enabled": False}).with_intervals(4))
    stiff = build_ocp(load_problem(f_, {**TASK_LAW, "mesh.convergence.enabled": False, "delay.standing_min_activation": 0.1})
                      .with_intervals(4))
    s = stiff.standing
    assert np.min(s.activation) >= 0.1 - 1e-8 and np.min(base.standing.activation) < 0.05
    np.testing.assert_allclose(s.posture_rad, base.standing.posture_rad, atol=0)
    f = numeric(explicit_dynamics(stiff)[0])
    y0 = np.concatenate([s.posture_rad, np.zeros(stiff.model.n_q), s.activation, s.tendon_force_n])
    assert np.max(np.abs(f(y0, s.activation, np.array([stiff.platform[0, 0], 0.0, 0.0]))[0])) < 1e-6
    fast, slow = standing_stability(base, 0.1), standing_stability(stiff, 0.1)
    assert slow["growth_rate_1_s"] < fast["growth_rate_1_s"] - 2.0
    assert slow["standing_min_activation"] == 0.1 and fast["standing_min_activation"] is None


@pytest.mark.parametrize("a, b, tau", [(0.0, -2.0, 0.3), (1.5, -4.0, 0.2), (-1.0, 3.0, 0.1), (17.75, -40.0, 0.1),
                                       (1.0 + 2.0j, -3.0, 0.2)])  # the last: a complex (modal) plant
def test_delayed_generator_finds_the_rightmost_root_of_a_scalar_delayed_system(a, b, tau):
    """x' = a x + b x(t - tau): its roots are a + W_k(b tau e^(-a tau)) / tau, the rightmost on the principal
    branch of Lambert's W (Asl & Ulsoy, J Dyn Sys Meas Control 125:215, 2003)."""
    from scipy.special import lambertw

    from colloc_balance.verify.policy import delayed_generator

    exact = a + lambertw(b * tau * np.exp(-a * tau), 0) / tau
    roots = np.linalg.eigvals(delayed_generator(np.array([[a]]), np.array([[b]]), tau))
    got = roots[np.argmax(roots.real)]
    assert got.real == pytest.approx(exact.real, abs=1e-8)
    assert (abs(got.imag) if np.isrealobj(a) else got.imag) == pytest.approx(abs(exact.imag) if np.isrealobj(a) else exact.imag, abs=1e-8)


def test_closed_loop_standing_of_the_ramp_law_is_the_open_loop_and_a_linear_law_root_solves_its_equation():
    """The ramp law is flat at standing, so its loop's rightmost root is the open-loop growth rate; with a linear
    law the root found by the generator solves det(s I - A - B L C e^(-s tau)) = 0 (smallest singular value ~0)."""
    from dataclasses import replace

    from colloc_balance.transcription.ocp import build_ocp
    from colloc_balance.verify.policy import closed_loop_standing, standing_stability

    problem = load_problem(OPEN_TRUNK, {**TASK_LAW, "mesh.convergence.enabled": False}).with_intervals(4)
    ocp = build_ocp(problem)
    gains = np.random.default_rng(5).uniform(0, 0.05, ocp.feedback.n_gains)
    flat = closed_loop_standing(ocp, gains)
    assert flat["abscissa_1_s"] == pytest.approx(standing_stability(ocp, 0.1)["growth_rate_1_s"], abs=1e-6)
    assert not flat["holds_standing"] and flat["feedthrough"] == 0.0
    linear = build_ocp(replace(problem, control=replace(problem.control, rectification="none")))
    signed = np.random.default_rng(5).uniform(-0.05, 0.05, linear.feedback.n_gains)
    got = closed_loop_standing(linear, signed)
    assert abs(got["abscissa_1_s"] - flat["abscissa_1_s"]) > 0.05  # the law acts at standing (measured: -0.12 /s)
    # the characteristic matrix at the root, from the same A, B, C built independently here
    import casadi as ca

    from colloc_balance.verify.policy import sense_function
    from colloc_balance.verify.simulate import explicit_numeric_ab

    st = linear.standing
    y0 = st.state(True)
    plat = np.array([linear.platform[0, 0], 0.0, 0.0])
    a, b = (np.array(v) for v in explicit_numeric_ab(linear)[1](y0, st.activation, plat))
    y, yd = ca.SX.sym("y", len(y0)), ca.SX.sym("yd", len(y0))
    rows = sense_function(linear)(y, yd, plat)[:5, :]  # the five task-level rows (then q and qdot)
    s_y, s_yd = (np.array(v) for v in ca.Function("j", [y, yd], [ca.jacobian(rows, y), ca.jacobian(rows, yd)])(y0, 0 * y0))
    law = linear.feedback
    to_si = np.array([0.01, 0.01, 0.01, 1.0, 1.0])
    c = (s_y + s_yd @ a) * (to_si / law.scales())[:, None]
    bl_c = b @ linear.excitation_map @ law.gain_matrix(signed) @ c
    s = got["abscissa_1_s"] + 2j * np.pi * got["frequency_hz"]
    sv = np.linalg.svd(s * np.eye(len(y0)) - a - bl_c * np.exp(-s * law.tau_s), compute_uv=False)
    assert sv[-1] / sv[0] < 1e-10


# ---------------------------------------------------------------------------------------- joint signals

JOINTS = {"mesh.convergence.enabled": False, "control.rectification": "none",
          "control.signals": ["com_velocity", "joint_angles", "joint_velocities"]}


def test_joint_signals_expand_over_the_rotational_coordinates_and_sense_the_joints_relative_to_standing():
    """``joint_angles`` / ``joint_velocities`` are one signal per rotational coordinate (the sagittal model's
    three), sensed as the angle relative to quiet standing over 5 deg and the angular velocity over 50 deg/s:
    exact linear reads of the state, so the check is to round-off (1e-12)."""
    from colloc_balance.model.schema import load_model
    from colloc_balance.transcription.feedback import rotational_coordinates
    from colloc_balance.transcription.ocp import build_ocp
    from colloc_balance.verify.policy import sense_function

    ocp = build_ocp(load_problem(OPEN_TRUNK, {**TASK_LAW, **JOINTS}).with_intervals(4))
    law = ocp.feedback
    coords = ("ankle_dorsiflexion", "knee_flexion", "hip_flexion")
    assert law.signal_names == ("com_velocity",) + tuple(c + "_angle" for c in coords) + tuple(
        c + "_velocity" for c in coords)
    assert law.column_names == list(law.signal_names)  # signed gains: one column per signal
    assert ocp.layout.n_gains == 46 * 7 and ocp.layout.n_sensed == 7 * len(ocp.times)
    # the 3D model's translations are not joint angles; its pelvis orientation and every joint angle are
    rot3d = rotational_coordinates(load_model(ROOT / "models" / "gait2392_3d.yaml"))
    assert len(rot3d) == 17 and not {"pelvis_tx", "pelvis_ty", "pelvis_tz"} & set(rot3d)
    s = ocp.standing
    y = np.concatenate([s.posture_rad, np.zeros(3), s.activation, s.tendon_force_n])
    dq, dv = np.radians([1.0, -2.0, 3.0]), np.radians([10.0, 20.0, -40.0])
    y[:3] += dq
    y[3:6] = dv
    z = ocp.feedback.sense_scaled(np.array(sense_function(ocp)(y, np.zeros_like(y), np.array([ocp.platform[0, 0], 0, 0]))))
    np.testing.assert_allclose(z[1:4, 0], dq / math.radians(5.0), rtol=0, atol=1e-12)
    np.testing.assert_allclose(z[4:7, 0], dv / math.radians(50.0), rtol=0, atol=1e-12)
    # the fast knee mode, nearly invisible to task-level signals, is seen by the knee angle at 1 deg per 5 deg
    from colloc_balance.verify.policy import unstable_modes_seen

    fast = unstable_modes_seen(ocp)[0]
    assert fast["largest_coordinate"] == "knee_flexion"
    assert fast["sensed_scales_per_deg"]["knee_flexion_angle"] == pytest.approx(0.2, rel=1e-9)


def test_a_small_solve_with_joint_signals_holds_its_law_and_the_replay_reads_the_same_signals():
    """A 6-interval solve of a law of the CoM velocity and the joints: the excitations are the law at every
    node, and the replay's law, fed the collocation's own delayed source rows, gives the same excitations."""
    from colloc_balance.solver.ipopt import solve_on_mesh

    problem = load_problem(ROOT / "problems" / "set1_trunk.yaml", {**SMALL, **JOINTS, **FEEDBACK})
    sol = solve_on_mesh(problem)
    assert sol.success, sol.status
    residual, lo, hi = _law_residual_and_bounds(sol)
    assert residual < 1e-6 and lo >= problem.bounds.activation[0] - 1e-8 and hi <= problem.bounds.activation[1] + 1e-8
    cols = sol.ocp.scheme.node_columns(len(sol.ocp.nodes))[sol.ocp.nodes > 0.1 + 1e-12]
    assert np.max(np.abs(_replayed_law_at_nodes(sol) - sol.excitations[:, cols])) < 1e-6


# ---------------------------------------------------------------------------------------- the standing law

def test_the_standing_law_search_stabilises_a_scalar_delayed_system_inside_its_analytic_region():
    """y' = a y + b k y(t - tau) with a = 2 /s, b = 1, tau = 0.2 s: stable exactly for k in (-k_max, -a), k_max =
    xi / (tau sin xi) with xi in (0, pi/2) the root of xi = a tau tan(xi) (Hayes 1950). From k = 0 (root +2 /s)
    the search must end inside that region with a negative root; the gradient of log J agrees with a central
    difference (1e-4 relative: steps of 1e-4 on a smooth function)."""
    from scipy.optimize import brentq

    from colloc_balance.solver.standing_law import quasi_newton, rightmost_root, smoothed_abscissa

    a, b, c, tau = np.array([[2.0]]), np.array([[1.0]]), np.array([[1.0]]), 0.2
    xi = brentq(lambda x: x - 2.0 * tau * math.tan(x), 1e-6, math.pi / 2 - 1e-9)
    k_max = xi / (tau * math.sin(xi))
    # the region's ends against the generator's roots (24 nodes): just inside stable, just outside not
    for k_edge, inside in ((-2.0 - 0.05, True), (-2.0 + 0.05, False), (-k_max + 0.05, True), (-k_max - 0.05, False)):
        assert (rightmost_root(a, b, c, tau, np.array([[k_edge]]), 24) < 0) == inside
    value = smoothed_abscissa(a, b, c, tau, 8, 3.0)
    k0 = np.array([-1.0])
    fd = (value(k0 + 1e-4)[0] - value(k0 - 1e-4)[0]) / 2e-4
    assert value(k0)[1][0] == pytest.approx(fd, rel=1e-4)
    k, root = np.zeros(1), 2.0
    for _ in range(8):
        k = quasi_newton(smoothed_abscissa(a, b, c, tau, 8, root + max(0.5, 0.2 * abs(root))), k, 50.0, 20)
        root = rightmost_root(a, b, c, tau, k.reshape(1, 1), 8)
    assert root < 0 and -k_max < k[0] < -2.0
    assert rightmost_root(a, b, c, tau, k.reshape(1, 1), 24) == pytest.approx(root, abs=1e-3)


def test_a_standing_law_file_is_added_to_the_law_and_sets_its_loop_at_standing(tmp_path):
    """``control.standing_law``: K0 is read, checked against the law's signals, added to the ramp law (flat at
    standing), so the loop at standing is K0's: the reported root equals the root of y' = A y + B K0 C y(t - tau)
    computed here from the same A, B, C. The transcription, the replay's law and the start fit all add it."""
    from colloc_balance.solver.ipopt import solve_on_mesh
    from colloc_balance.transcription.feedback import solution_source
    from colloc_balance.transcription.ocp import build_ocp
    from colloc_balance.verify.policy import CLOSED_LOOP_NODES, closed_loop_standing, standing_loop
    from colloc_balance.solver.standing_law import rightmost_root

    over = {**SMALL, "control.signals": ["com_velocity", "joint_angles"]}
    names = ["com_velocity", "ankle_dorsiflexion_angle", "knee_flexion_angle", "hip_flexion_angle"]
    k0 = np.random.default_rng(5).normal(scale=0.01, size=(46, 4))
    f = tmp_path / "law.npz"
    np.savez(f, gains=k0, signals=np.array(names))
    with pytest.raises(ProblemFileError, match="control.standing_law"):
        load_problem(ROOT / "problems" / "set1_trunk.yaml", {**over, "control.standing_law": str(tmp_path / "none.npz")})
    bad = tmp_path / "bad.npz"
    np.savez(bad, gains=k0, signals=np.array(names[::-1]))
    with pytest.raises(ValueError, match="control.standing_law"):
        build_ocp(load_problem(ROOT / "problems" / "set1_trunk.yaml", {**over, "control.standing_law": str(bad)}))
    problem = load_problem(ROOT / "problems" / "set1_trunk.yaml", {**over, "control.standing_law": str(f)})
    ocp = build_ocp(problem)
    np.testing.assert_array_equal(ocp.feedback.k_standing, k0)
    a, b, c, _ = standing_loop(ocp)
    got = closed_loop_standing(ocp, np.full(ocp.layout.n_gains, 0.3))
    want = rightmost_root(a, b @ ocp.excitation_map, c, 0.1, k0, CLOSED_LOOP_NODES)
    assert got["abscissa_1_s"] == pytest.approx(want, abs=1e-9)
    sol = solve_on_mesh(problem)
    assert sol.success, sol.status
    cols = sol.ocp.scheme.node_columns(len(sol.ocp.nodes))[sol.ocp.nodes > 0.1 + 1e-12]
    assert np.max(np.abs(_replayed_law_at_nodes(sol) - sol.excitations[:, cols])) < 1e-6
    # the fixed law acts: the same gains without it give other excitations
    law = sol.ocp.feedback
    z = law.delayed_scaled(solution_source(sol))
    assert np.max(np.abs(law.standing_term(z))) > 1e-4


def test_with_gains_none_only_the_standing_law_and_the_feedforward_act(tmp_path):
    """``control.gains: none``: no gain variables (so no dense gain columns in the NLP); the excitations after the
    delay are e_stand + K0 z(t - tau) + the feedforward, and the replay's law reads the same. Without a standing
    law, or with synergies, the file is refused naming the key."""
    from colloc_balance.solver.ipopt import solve_on_mesh
    from colloc_balance.transcription.ocp import build_ocp

    over = {**SMALL, "control.signals": ["com_velocity", "joint_angles"], "control.gains": "none"}
    names = ["com_velocity", "ankle_dorsiflexion_angle", "knee_flexion_angle", "hip_flexion_angle"]
    f = tmp_path / "law.npz"
    np.savez(f, gains=np.random.default_rng(5).normal(scale=0.01, size=(46, 4)), signals=np.array(names))
    for bad, key in (({}, "control.gains"), ({"control.standing_law": str(f), "control.synergies": 2},
                                              "control.synergies")):
        with pytest.raises(ProblemFileError) as err:
            load_problem(ROOT / "problems" / "set1_trunk.yaml", {**over, **bad})
        assert err.value.key == key
    problem = load_problem(ROOT / "problems" / "set1_trunk.yaml",
                           {**over, "control.standing_law": str(f), "control.feedforward": "free"})
    ocp = build_ocp(problem)
    assert ocp.layout.n_gains == 0 and ocp.layout.n_feedforward > 0
    law = ocp.feedback
    assert np.array_equal(law.gain_matrix(np.zeros(0)), np.zeros((law.n_e, law.n_dir)))
    sol = solve_on_mesh(problem)
    assert sol.success, sol.status
    cols = sol.ocp.scheme.node_columns(len(sol.ocp.nodes))[sol.ocp.nodes > 0.1 + 1e-12]
    assert np.max(np.abs(_replayed_law_at_nodes(sol) - sol.excitations[:, cols])) < 1e-6
    assert np.max(np.abs(np.asarray(sol.ocp.layout.feedforward(sol.w)))) > 1e-4  # what the NLP chose


def test_a_feedback_solve_runs_without_ipopts_gradient_based_scaling_unless_the_problem_asks_for_it():
    """A delayed-feedback NLP gets ``nlp_scaling_method: none`` (its start's gradients would set the scaling for
    the whole solve); an open-loop one keeps Ipopt's default; ``solver.ipopt`` overrides either."""
    from colloc_balance.solver.ipopt import ipopt_options
    from colloc_balance.transcription.ocp import build_ocp

    fb = build_ocp(load_problem(ROOT / "problems" / "set1_trunk.yaml", SMALL).with_intervals(4))
    ol = build_ocp(load_problem(ROOT / "problems" / "set1_trunk.yaml").with_intervals(4))
    asked = build_ocp(load_problem(ROOT / "problems" / "set1_trunk.yaml",
                                   {**SMALL, "solver.ipopt": {"nlp_scaling_method": "gradient-based"}}).with_intervals(4))
    assert ipopt_options(fb)["ipopt.nlp_scaling_method"] == "none"
    assert "ipopt.nlp_scaling_method" not in ipopt_options(ol)
    assert ipopt_options(asked)["ipopt.nlp_scaling_method"] == "gradient-based"


def test_gain_signals_restrict_the_optimised_gains_and_the_standing_law_still_reads_every_signal(tmp_path):
    """``control.gain_signals``: the optimised gains fill only the columns of those signals (the others are 0 in G
    and carry no variable), the standing law K0 still reads every sensed signal; a small solve holds the law at every
    node and the replay's law reads the same. Without a standing law, with gains: none or with a signal not sensed,
    the file is refused naming the key."""
    from colloc_balance.solver.ipopt import solve_on_mesh
    from colloc_balance.transcription.ocp import build_ocp

    over = {**SMALL, "control.signals": ["com_velocity", "joint_angles"]}
    names = ["com_velocity", "ankle_dorsiflexion_angle", "knee_flexion_angle", "hip_flexion_angle"]
    f = tmp_path / "law.npz"
    np.savez(f, gains=np.random.default_rng(5).normal(scale=0.01, size=(46, 4)), signals=np.array(names))
    for bad, key in (({"control.gain_signals": ["com_velocity"]}, "control.gain_signals"),
                     ({"control.standing_law": str(f), "control.gain_signals": ["trunk_angle"]}, "control.gain_signals"),
                     ({"control.standing_law": str(f), "control.gain_signals": ["com_velocity"], "control.gains": "none"},
                      "control.gain_signals")):
        with pytest.raises(ProblemFileError) as err:
            load_problem(ROOT / "problems" / "set1_trunk.yaml", {**over, **bad})
        assert err.value.key == key
    problem = load_problem(ROOT / "problems" / "set1_trunk.yaml",
                           {**over, "control.standing_law": str(f), "control.gain_signals": ["com_velocity"]})
    ocp = build_ocp(problem)
    law = ocp.feedback
    assert law.n_dir == 8 and list(law.gain_columns) == [0, 1]  # com_velocity+ and - of the ramp law
    assert ocp.layout.n_gains == 46 * 2
    v = np.arange(1.0, 46 * 2 + 1)
    g = law.gain_matrix(v)
    assert g.shape == (46, 8) and np.array_equal(g[:, :2], v.reshape(46, 2, order="F")) and not g[:, 2:].any()
    g_sym = ca.Function("g", [sx := ca.SX.sym("v", 92)], [law.gain_matrix(sx)])(v)
    np.testing.assert_array_equal(np.asarray(g_sym), g)
    sol = solve_on_mesh(problem)
    assert sol.success, sol.status
    residual, lo, hi = _law_residual_and_bounds(sol)
    assert residual < 1e-6 and lo >= problem.bounds.activation[0] - 1e-8
    cols = sol.ocp.scheme.node_columns(len(sol.ocp.nodes))[sol.ocp.nodes > 0.1 + 1e-12]
    assert np.max(np.abs(_replayed_law_at_nodes(sol) - sol.excitations[:, cols])) < 1e-6


def test_a_standing_law_found_for_another_standing_is_refused(tmp_path):
    """The file records what its law was found for (model file, overrides, floor, delay); another problem that
    reads it gets an error naming the key and the difference."""
    from colloc_balance.transcription.ocp import build_ocp
    from colloc_balance.solver.standing_law import StandingLaw, law_context

    over = {**SMALL, "control.signals": ["com_velocity"], "delay.standing_min_activation": 0.1}
    problem = load_problem(ROOT / "problems" / "set1_trunk.yaml", over)
    model = build_ocp(problem.with_intervals(4)).model
    f = tmp_path / "law.npz"
    StandingLaw(np.zeros((46, 1)), ("com_velocity",), -1.0, 5.0, 0.1, 0.1, 1, 0.0, (0.0, 0.0),
                law_context(problem, model)).save(f)
    build_ocp(load_problem(ROOT / "problems" / "set1_trunk.yaml", {**over, "control.standing_law": str(f)}))
    other = {**over, "control.standing_law": str(f), "delay.standing_min_activation": 0.2}
    with pytest.raises(ValueError, match="control.standing_law.*standing_min_activation"):
        build_ocp(load_problem(ROOT / "problems" / "set1_trunk.yaml", other))


def test_a_standing_law_found_with_the_model_text_a_regenerated_model_replaced_is_accepted(tmp_path):
    """A law records the model text's digest; the text a regenerated shipped model replaced is the same model
    (``model.digest``), any other text is refused, naming the key."""
    from colloc_balance.model.digest import REPLACED_MODEL_TEXTS
    from colloc_balance.transcription.ocp import build_ocp
    from colloc_balance.solver.standing_law import StandingLaw, law_context

    over = {**SMALL, "control.signals": ["com_velocity"]}
    problem = load_problem(ROOT / "problems" / "set1_trunk.yaml", over)
    model = build_ocp(problem.with_intervals(4)).model
    for digest, ok in [(REPLACED_MODEL_TEXTS[model.content_sha256][0], True), ("0" * 64, False)]:
        f = tmp_path / f"law_{ok}.npz"
        StandingLaw(np.zeros((46, 1)), ("com_velocity",), -1.0, 5.0, 0.1, 0.1, 1, 0.0, (0.0, 0.0),
                    {**law_context(problem, model), "model_sha256": digest}).save(f)
        reading = load_problem(ROOT / "problems" / "set1_trunk.yaml", {**over, "control.standing_law": str(f)})
        if ok:
            build_ocp(reading)
        else:
            with pytest.raises(ValueError, match="control.standing_law.*model_sha256"):
                build_ocp(reading)


@pytest.mark.figures  # a feedback case's own figures (gains heat map, contributions) are drawn here
def test_a_family_starts_on_the_replays_of_a_finished_cases_law_or_on_every_profiles_own_optimum(tmp_path,
                                                                                                   monkeypatch):
    """``solve FAMILY --start-from CASE``: the case's optimised law (its gains) starts every profile, each on its own
    replay of that law under its own profile; a profile with the case's own perturbation starts on exactly the
    case's policy replay, inside the bounds (the same integrator on the same inputs: to round-off, 1e-9). A case of
    another law is refused, naming the control block. ``--start-from A --start-from B`` (one folder per profile, in
    order): every profile starts on its own optimum's trajectory as it is, with one set of gains fitted to all of
    them (non-negative least squares on every member's optimum, as the open-loop fit does); folders out of order or
    too many are refused, naming the folder and the profile, before anything is built. Those optima come from
    ``family_start: alone`` (``solve_profiles_alone``): each profile solved as its own case, kept once finished;
    that key says where a family starts, not what it solves, so it leaves the configuration hash alone."""
    import yaml

    from colloc_balance.cli import main
    from colloc_balance.output.results import FIGURES_ENV
    from colloc_balance.solver.family_nlp import family_starts
    from colloc_balance.solver.feedback_start import open_loop_fit_data, shared_fitted_gains
    from colloc_balance.studies.case import load_case
    from colloc_balance.studies.family import law_of_case, member_folders, solve_profiles_alone
    from colloc_balance.transcription.ocp import build_ocp
    from colloc_balance.verify.policy import policy_replay

    shipped = ROOT / "problems" / "feedback" / "set1_trunk.yaml"  # a law that holds: the shipped standing law under it
    small = {"mesh.intervals": 6, "solver.print_level": 0, "solver.max_iterations": 3}
    slow = {"peak_acceleration_g": 0.2, "peak_velocity_cm_s": 25.0}
    doc = {"extends": str(shipped), "case": "fam", "perturbations": [{"name": "same"}, {"name": "slow", **slow}]}
    f = tmp_path / "fam.yaml"
    f.write_text(yaml.safe_dump(doc))
    problem = load_problem(f, small)
    # every profile solved alone first (family_start: alone), as its own case; a second call keeps those folders
    folders = solve_profiles_alone(problem, tmp_path / "one", print_level=0, log=lambda *a: None)
    assert folders == [tmp_path / "one" / "fam" / "alone" / c for c in ("fam_same", "fam_slow")]
    sols = [load_case(d) for d in folders]
    stamps = [(d / "summary.json").stat().st_mtime_ns for d in folders]
    said = []
    assert solve_profiles_alone(problem, tmp_path / "one", print_level=0, log=said.append) == folders
    assert [(d / "summary.json").stat().st_mtime_ns for d in folders] == stamps and all("kept" in m for m in said)
    # the same profile written by hand (the family's case file, its perturbation and case name) is the same problem
    own = tmp_path / "slow.yaml"
    own.write_text(yaml.safe_dump({"extends": str(shipped), "case": "fam_slow", "perturbation": slow}))
    assert load_problem(own, small).config_hash() == problem.profile(1).config_hash()
    monkeypatch.setenv(FIGURES_ENV, "none")
    sol, folder = sols[0], folders[0]
    for name in ("gains.png", "feedback_contributions.png", "trajectories.png", "motion.gif"):
        assert (folder / name).stat().st_size > 10_000, name
        assert f'src="{name}"' in (folder / "index.html").read_text(), name
    gains = law_of_case(problem, folder)
    lay = sol.ocp.layout
    np.testing.assert_array_equal(gains, np.asarray(sol.w)[lay.size - lay.n_gains:])
    problems = [problem.profile(i) for i in range(2)]
    ocps = [build_ocp(p) for p in problems]
    starts, records, _ = family_starts(ocps, problems, log=lambda *a: None, law_gains=gains)
    for o, v in zip(ocps, starts):
        np.testing.assert_array_equal(np.asarray(v)[lay.size - lay.n_gains:], np.clip(gains, 0.0, np.inf))
    x = [np.asarray(o.layout.split(v)[0]) * o.x_scale[:, None] for o, v in zip(ocps, starts)]
    lo, hi = (np.asarray(ocps[0].layout.split(b)[0]) * ocps[0].x_scale[:, None] for b in (ocps[0].lbw, ocps[0].ubw))
    replay = np.clip(policy_replay(sol).states, lo, hi)  # a start is held inside the bounds
    np.testing.assert_allclose(x[0], replay, atol=1e-9)
    assert np.max(np.abs(x[1] - x[0])) > 1e-3  # the other profile's replay of the same law
    assert all("given law" in r["from"] for r in records)
    # every profile on its own optimum, one fitted law
    starts, records, _ = family_starts(ocps, problems, log=lambda *a: None, members=member_folders(problem, folders))
    fitted = shared_fitted_gains(ocps[0].feedback, [open_loop_fit_data(s) for s in sols])
    head = lay.size - lay.n_gains
    for o, v, s, r in zip(ocps, starts, sols, records):
        np.testing.assert_array_equal(np.asarray(v)[head:], np.clip(fitted, o.lbw[head:], o.ubw[head:]))
        np.testing.assert_array_equal(np.asarray(v)[:head], np.clip(np.asarray(s.w)[:head], o.lbw[:head], o.ubw[:head]))
        assert "own optimum" in r["from"] and r["shared_law_max_excitation_miss"] >= 0.0
    with pytest.raises(ValueError, match=r"fam_slow.*is not profile 1 of the family, 'fam_same'"):
        member_folders(problem, folders[::-1])
    with pytest.raises(ValueError, match="3 case folders for a family of 2 profiles"):
        member_folders(problem, folders + folders[:1])
    assert main(["solve", str(f), "--out", str(tmp_path / "out"), "--set", "mesh.intervals=6",
                 "--start-from", str(folders[1]), "--start-from", str(folders[0])]) == 2  # before anything is built
    assert not (tmp_path / "out").exists()
    # the command line takes the file's family_start: alone solves the profiles alone, then the family from them;
    # --start-from goes before it (here the family itself is not solved: only where it starts is looked at)
    import colloc_balance.studies.family as family_mod

    calls = []
    monkeypatch.setattr(family_mod, "solve_profiles_alone", lambda p, out, **kw: calls.append(("alone", out)) or folders)
    monkeypatch.setattr(family_mod, "run_family", lambda p, out, **kw: calls.append(
        ("family", kw["members"] and [m["folder"] for m in kw["members"]], kw["law_gains"] is not None))
        or {"success": True, "profiles": []})
    out = tmp_path / "cli"
    cli = ["solve", str(f), "--out", str(out)] + [a for k, v in small.items() for a in ("--set", f"{k}={v}")]
    assert main(cli + ["--set", "family_start=alone"]) == 0
    assert calls == [("alone", str(out)), ("family", [str(d) for d in folders], False)]
    calls.clear()
    assert main(cli + ["--set", "family_start=alone", "--start-from", str(folders[0])]) == 0
    assert calls == [("family", None, True)]  # one folder: that case's law, no solves alone
    calls.clear()
    assert main(cli) == 0
    assert calls == [("family", None, False)]  # together: control.start
    monkeypatch.undo()
    monkeypatch.setenv(FIGURES_ENV, "none")
    assert main(["solve", str(shipped), "--out", str(tmp_path / "out"), "--set", "family_start=alone"]) == 2  # one case
    assert not (tmp_path / "out").exists()
    alone = load_problem(f, {**small, "family_start": "alone"})
    assert alone.family_start == "alone" and problem.family_start == "together"
    assert alone.config_hash() == problem.config_hash()  # where it starts, not what it solves
    assert alone.profile(1).config_hash() == problem.profile(1).config_hash() == load_problem(own, small).config_hash()
    with pytest.raises(ProblemFileError, match="'together', 'alone'") as err:
        load_problem(f, {**small, "family_start": "apart"})
    assert err.value.key == "family_start"
    with pytest.raises(ProblemFileError, match="without perturbations") as err:
        load_problem(shipped, {"family_start": "alone"})
    assert err.value.key == "family_start"
    with pytest.raises(ProblemFileError, match="rectification_width: null"):  # law.yaml's width, meaningless here
        load_problem(f, {**small, "control.rectification": "none"})
    other = load_problem(f, {**small, "control.rectification": "none", "control.rectification_width": None})
    assert other.control.rectification == "none"
    with pytest.raises(ValueError, match="control block"):
        law_of_case(other, folder)


def test_the_laws_slope_at_a_point_is_its_derivative():
    """``FeedbackLaw.slope`` (d e / d z at one point, the frozen loop's L) against central differences of the law's
    excitation, at a point where some directions are on the ramp's quadratic part, some on its linear part and
    some flat; and without rectification it is the signed gains plus K0."""
    from dataclasses import replace

    from colloc_balance.transcription.ocp import build_ocp

    problem = load_problem(OPEN_TRUNK, {**TASK_LAW, "mesh.convergence.enabled": False}).with_intervals(4)
    law = build_ocp(problem).feedback
    gains = np.random.default_rng(3).uniform(0, 0.5, law.n_gains)
    w = law.control.rectification_width
    z = np.array([0.3 * w, -2.0 * w, 0.0, 5.0 * w, -0.6 * w])  # quadratic, linear (-), flat, linear (+), quadratic (-)

    def excitation(zz):
        return law.e_stand + np.asarray(law.gain_matrix(gains)) @ law.directions(zz[:, None])[:, 0]

    h = 1e-7 * w  # inside each piece of the ramp (C^1, piecewise quadratic): differences exact to rounding
    fd = np.column_stack([(excitation(z + h * e) - excitation(z - h * e)) / (2 * h) for e in np.eye(len(z))])
    np.testing.assert_allclose(law.slope(gains, z), fd, atol=1e-7)
    assert np.all(law.slope(gains, z)[:, 2] == 0.0)  # the flat direction
    linear = build_ocp(replace(problem, control=replace(problem.control, rectification="none"))).feedback
    signed = np.random.default_rng(3).uniform(-0.5, 0.5, linear.n_gains)
    np.testing.assert_array_equal(linear.slope(signed, z), linear.gain_matrix(signed))


def test_the_loop_frozen_at_quiet_standing_is_the_standing_loop(tmp_path):
    """On a still platform, a 'solution' resting at quiet standing has the same loop at every instant: the frozen
    loop's root at every sample equals ``closed_loop_standing``'s for a linear law plus a standing law K0 (A, B, C
    built there from the standing linearisation, here from the explicit dynamics at each point)."""
    from types import SimpleNamespace

    from colloc_balance.transcription.ocp import build_ocp
    from colloc_balance.verify.policy import CLOSED_LOOP_NODES, closed_loop_standing, frozen_loop

    names = ["com_velocity", "ankle_dorsiflexion_angle", "knee_flexion_angle", "hip_flexion_angle"]
    k0 = np.random.default_rng(7).normal(scale=0.01, size=(46, 4))
    f = tmp_path / "law.npz"
    np.savez(f, gains=k0, signals=np.array(names))
    over = {**SMALL, "control.signals": ["com_velocity", "joint_angles"], "control.standing_law": str(f),
            "control.rectification": "none", "perturbation": {"type": "none"}}
    problem = load_problem(OPEN_TRUNK, over)
    ocp = build_ocp(problem)
    assert np.all(ocp.platform == 0.0)
    gains = np.random.default_rng(7).uniform(-0.05, 0.05, ocp.feedback.n_gains)
    w = np.array(ocp.w0, float)
    w[ocp.layout.size - ocp.layout.n_gains:] = gains
    st = ocp.standing
    n = len(ocp.times)
    sol = SimpleNamespace(ocp=ocp, w=w, times=ocp.times, states=np.tile(st.state(ocp.elastic)[:, None], (1, n)),
                          excitations=np.tile(np.asarray(st.activation, float)[:, None], (1, n)))
    want = closed_loop_standing(ocp, gains)["abscissa_1_s"]
    got = frozen_loop(sol, nodes=CLOSED_LOOP_NODES)
    assert len(got["roots_1_s"]) >= 3 and got["times_s"][-1] == pytest.approx(ocp.times[-1])
    np.testing.assert_allclose(got["roots_1_s"], want, atol=1e-8)
    assert got["end_root_1_s"] == pytest.approx(want, abs=1e-8)
    span = got["times_s"][-1] - got["times_s"][0]  # a constant root: the growth is root x span where it is right of 0
    assert got["unstable_growth"] == pytest.approx(max(want, 0.0) * span, rel=1e-9)


def test_the_law_at_every_collocation_point_sets_the_midpoints_as_the_replay_does():
    """``control.law_points: points``: the Hermite-Simpson midpoints after the delay are variables set by the law
    (the replay's law fed the collocation's delayed signals gives them, 1e-6 = Ipopt's constraint tolerance), not
    the average of the nodes' values."""
    from colloc_balance.solver.ipopt import solve_on_mesh
    from colloc_balance.transcription.feedback import solution_source
    from colloc_balance.verify.policy import policy_control

    problem = load_problem(ROOT / "problems" / "set1_trunk.yaml", {**SMALL, "control.law_points": "points"})
    sol = solve_on_mesh(problem)
    assert sol.success, sol.status
    law, ocp = sol.ocp.feedback, sol.ocp
    assert len(law.mid_times_s) == ocp.layout.n_mid_cols == 5  # 6 intervals of 0.25 s: the delay ends in the first
    np.testing.assert_allclose(law.mid_times_s, 0.5 * (ocp.nodes[1:] + ocp.nodes[:-1])[1:], rtol=0, atol=1e-15)
    control = policy_control(sol)
    src = solution_source(sol) @ law.mid_delay_map.T
    replayed = np.column_stack([control(t, src[:, i]) for i, t in enumerate(law.mid_times_s)])
    mid_cols = 2 * np.arange(1, 6) + 1
    assert np.max(np.abs(replayed - sol.excitations[:, mid_cols])) < 1e-6
    average = 0.5 * (sol.excitations[:, mid_cols - 1] + sol.excitations[:, mid_cols + 1])
    assert np.max(np.abs(average - sol.excitations[:, mid_cols])) > 1e-3  # the law is not linear between nodes
    free_nodes = ocp.scheme.node_columns(len(ocp.nodes))[ocp.nodes > 0.1 + 1e-12]
    np.testing.assert_allclose(_replayed_law_at_nodes(sol), sol.excitations[:, free_nodes], rtol=0,
                               atol=1e-6)  # and still at the nodes
    lo, hi = problem.bounds.activation
    assert sol.excitations.min() >= lo - 1e-8 and sol.excitations.max() <= hi + 1e-8
    with pytest.raises(ProblemFileError, match="control.law_points"):
        load_problem(ROOT / "problems" / "set1_trunk.yaml", {**SMALL, "control.law_points": "midpoints"})
    # the per-interval check under the law: finite, one figure per interval; fed the collocation's own excitations
    # instead of the law it is the ordinary per-interval check (to the integrator's tolerance, rtol 1e-6 of ~1 rad)
    from colloc_balance.verify import policy
    from colloc_balance.verify.simulate import excitation_function, interval_check

    under_law = policy.law_interval_check(sol)
    assert under_law.shape == (6,) and np.all(np.isfinite(under_law)) and under_law.max() > 0
    e_coll = excitation_function(sol)
    original = policy.policy_control
    try:
        policy.policy_control = lambda s: (lambda t, z: e_coll(t))
        as_collocated = policy.law_interval_check(sol)
    finally:
        policy.policy_control = original
    np.testing.assert_allclose(as_collocated, interval_check(sol), rtol=0, atol=1e-4)



def test_a_price_on_the_gains_is_added_to_the_objective_and_shrinks_the_law():
    """control.gain_weight W adds W x sum G^2 (G per signal scale; with synergies the weights times the synergy
    gains) to the objective, and a solve with it returns a smaller law than one without."""
    from colloc_balance.solver.ipopt import solve_on_mesh
    from colloc_balance.transcription.ocp import build_ocp

    rng = np.random.default_rng(3)
    for extra in ({}, {"control.gains": "synergies", "control.synergies": 2}):
        free = build_ocp(load_problem(OPEN_TRUNK, {**SMALL, **extra}))
        priced = build_ocp(load_problem(OPEN_TRUNK, {**SMALL, **extra, "control.gain_weight": 0.5}))
        assert "gain_price" in priced.term_names and "gain_price" not in free.term_names
        w = free.w0.copy()
        lo, hi = free.layout.gains(free.lbw), free.layout.gains(free.ubw)
        gains = np.asarray(lo).ravel() + rng.random(free.layout.n_gains) * np.minimum(np.asarray(hi).ravel(), 2.0)
        w[len(w) - free.layout.n_gains:] = gains  # the gains are the decision vector's last block
        assert np.allclose(np.asarray(free.layout.gains(w)).ravel(), gains)
        f = [float(ca.Function("f", [o.nlp["x"], o.nlp["p"]], [o.nlp["f"]])(w, o.parameters())) for o in (free, priced)]
        G = free.feedback.gain_matrix(gains)
        assert f[1] - f[0] == pytest.approx(0.5 * float(np.sum(G ** 2)), rel=1e-9)
    sols = [solve_on_mesh(load_problem(OPEN_TRUNK, {**SMALL, "control.gain_weight": W})) for W in (0.0, 50.0)]
    assert all(s.success for s in sols), [s.status for s in sols]
    norms = [float(np.sum(np.asarray(s.ocp.layout.gains(s.w)) ** 2)) for s in sols]
    assert norms[1] < 0.8 * norms[0]  # the price shrinks the law (6.3 -> 3.8 measured)
    assert sols[1].terms["gain_price"] == pytest.approx(50.0 * norms[1], rel=1e-6)
    assert sum(sols[1].terms.values()) == pytest.approx(sols[1].objective, rel=1e-9)
    with pytest.raises(ProblemFileError) as err:
        load_problem(OPEN_TRUNK, {**SMALL, "control.gain_weight": -1.0})
    assert err.value.key == "control.gain_weight"
