"""Problem-file choices of the formulation: the feet-in-place constraints and the effort measures."""
from __future__ import annotations

from dataclasses import replace
from pathlib import Path

import numpy as np
import pytest

from colloc_balance.problem import cost as cost_mod
from colloc_balance.transcription.ocp import build_ocp
from colloc_balance.problem.problem_file import load_problem
from colloc_balance.problem.sections import Support
from colloc_balance.solver.ipopt import Solver
from colloc_balance.verify.checks import feet_report

PROBLEMS = Path(__file__).resolve().parent.parent / "problems"
FIXED_MESH = {"mesh.convergence.enabled": False}  # one mesh: mesh convergence has its own tests (test_refinement.py)
INTERVALS = 10  # ~0.17 s intervals after the delay: the free optimum goes 135 N and 0.059 beyond the band and cone below
BAND_N = 250.0  # the vertical-force band of the constrained solve (N about body weight)


def test_volume_weights_sum_to_the_muscle_count(model):
    w = cost_mod.effort_weights(model, "volume_weighted_activation_squared")
    assert w.sum() == pytest.approx(model.n_muscles, rel=1e-12)
    vol = np.array([m.max_isometric_force_N * m.optimal_fiber_length_m for m in model.muscles])
    np.testing.assert_allclose(w / w[0], vol / vol[0], rtol=1e-12)
    np.testing.assert_array_equal(cost_mod.effort_weights(model, "activation_cubed"), np.ones(model.n_muscles))


@pytest.mark.parametrize("measure, power", [("activation_squared", 2), ("activation_cubed", 3),
                                            ("volume_weighted_activation_squared", 2)])
def test_effort_signal_of_each_measure(measure, power):
    """The NLP's effort signal is the measure of the activations at every point."""
    p = replace(load_problem(PROBLEMS / "set1_com.yaml", FIXED_MESH).with_intervals(5), effort_measure=measure)
    ocp = build_ocp(p)
    rng = np.random.default_rng(0)
    w = ocp.w0.copy()
    x, u, e, ec = ocp.layout.split(w)
    n_q, n_m = ocp.model.n_q, ocp.model.n_muscles
    x = np.array(x)
    x[2 * n_q:2 * n_q + n_m] = rng.uniform(0.01, 1.0, size=(n_m, x.shape[1]))
    w = ocp.layout.pack(x, np.array(u), np.array(e), np.array(ec))
    sig = np.array(ocp.outputs(w, ocp.parameters())[3])
    a = x[2 * n_q:2 * n_q + n_m]
    weights = cost_mod.effort_weights(ocp.model, measure)
    np.testing.assert_allclose(sig[cost_mod.SIGNALS.index("effort_sum")], weights @ a ** power, rtol=1e-12)


@pytest.fixture(scope="module")
def free_and_constrained():
    """set1_com on a coarse mesh, without and with tight feet-in-place constraints."""
    p = load_problem(PROBLEMS / "set1_com.yaml", FIXED_MESH).with_intervals(INTERVALS)
    free = Solver(build_ocp(p), print_level=0).solve()
    tight = replace(p, support=Support(vertical_force_band_N=BAND_N, friction_coefficient=0.4))
    constrained = Solver(build_ocp(tight), print_level=0).solve()
    return free, constrained


def test_feet_constraints_bind_when_set_tight(free_and_constrained):
    free, constrained = free_and_constrained
    assert free.success and constrained.success, (free.status, constrained.status)
    f0, f1 = feet_report(free), feet_report(constrained)
    weight = f0["body_weight_N"]
    # unconstrained, the optimum leaves the band and the friction cone set below ...
    assert f0["max_vertical_deviation_N"] > BAND_N + 30.0 and f0["max_friction_ratio"] > 0.45
    # ... constrained, it keeps to them, up to Ipopt's constraint tolerance (1e-6) and bound relaxation: measured
    # 8e-6 N inside the band's edge and 9e-9 past the cone; allowed 1e-5 of body weight (7 mN) and 1e-5
    tol = 1e-5 * weight
    assert weight - BAND_N - tol <= f1["fy_min_N"] and f1["fy_max_N"] <= weight + BAND_N + tol
    assert f1["max_friction_ratio"] <= 0.4 + 1e-5
    # and they bind: the band and the cone are reached (to the same tolerances; the free optimum is at least 30 N
    # and 0.05 past them)
    assert f1["max_vertical_deviation_N"] == pytest.approx(BAND_N, abs=tol)
    assert f1["max_friction_ratio"] == pytest.approx(0.4, abs=1e-5)
    assert constrained.objective > free.objective


def test_excitation_regularisation_is_an_explicit_term_of_its_own():
    """effort.excitation_weight r adds r x k_mu x s_mu x S[sum_m e_m^2] (excitations at the points, the scheme's
    quadrature) as the term ``excitation_effort``; at r = 0 (the default) there is no such term and the
    configuration hash is the study's; a negative r is refused naming the key."""
    from colloc_balance.problem.sections import ProblemFileError

    plain = load_problem(PROBLEMS / "set1_com.yaml", FIXED_MESH).with_intervals(5)
    zero = load_problem(PROBLEMS / "set1_com.yaml", {**FIXED_MESH, "effort.excitation_weight": 0.0}).with_intervals(5)
    assert zero.config_hash() == plain.config_hash() and "excitation_effort" not in build_ocp(zero).term_names
    r = 0.3
    p = load_problem(PROBLEMS / "set1_com.yaml", {**FIXED_MESH, "effort.excitation_weight": r}).with_intervals(5)
    assert p.config_hash() != plain.config_hash()
    ocp = build_ocp(p)
    rng = np.random.default_rng(1)
    w = ocp.w0.copy()
    x, u, e, ec = ocp.layout.split(w)
    w = ocp.layout.pack(np.array(x), np.array(u), rng.uniform(0.01, 1.0, size=np.shape(e)), np.array(ec))
    out = ocp.outputs(w, ocp.parameters())
    E, terms = np.array(out[2]), np.array(out[5]).ravel()
    prm = dict(zip(cost_mod.PARAMETER_NAMES, ocp.parameters()))
    expected = r * prm["k_mu"] * prm["s_mu"] / cost_mod.SAMPLE_PERIOD_S * float(np.sum(E ** 2, axis=0) @ ocp.quad_window_s)
    assert terms[list(ocp.term_names).index("excitation_effort")] == pytest.approx(expected, rel=1e-12)
    assert np.ptp(E[:, -1]) > 0  # the random excitations reached the points (the check is not of a constant)
    with pytest.raises(ProblemFileError) as err:
        load_problem(PROBLEMS / "set1_com.yaml", {"effort.excitation_weight": -0.1})
    assert err.value.key == "effort.excitation_weight" and "set1_com.yaml" in str(err.value)
