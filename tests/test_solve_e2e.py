"""End to end on a coarse mesh: solve, cost terms, warm re-solve, forward re-check, result files."""
from __future__ import annotations

import json
from dataclasses import replace
from pathlib import Path

import numpy as np
import pytest

from colloc_balance.problem import Mesh, load_problem
from colloc_balance.simulate import forward_simulate
from colloc_balance.solve import Solver
from colloc_balance.ocp import build_ocp

PROBLEMS = Path(__file__).resolve().parent.parent / "problems"
COARSE_INTERVALS = 20  # 75 ms intervals: coarse, yet converges in ~150 iterations (12 needs ~850)


@pytest.fixture(scope="module")
def coarse():
    p = load_problem(PROBLEMS / "set1_com.yaml")
    p = replace(p, mesh=Mesh(COARSE_INTERVALS, "hermite-simpson"))
    ocp = build_ocp(p)
    sol = Solver(ocp, print_level=0).solve()
    return p, ocp, sol


def test_coarse_solve_succeeds(coarse):
    _, _, sol = coarse
    assert sol.success, sol.status
    # the terminal conditions of SPEC section 8 hold on the collocation trajectory
    assert abs(sol.signals["x_cm"][-1]) <= 0.5 and abs(sol.signals["xdot_cm_s"][-1]) <= 1.0
    assert abs(np.degrees(sol.signals["theta_rad"][-1])) <= 1.0


def test_cost_terms_sum_to_objective(coarse):
    _, _, sol = coarse
    assert sum(sol.terms.values()) == pytest.approx(sol.objective, rel=1e-10)
    assert sol.terms["trunk"] == 0.0  # k_theta = 0 in set1_com
    assert sol.terms["com"] > 0 and sol.terms["effort"] > 0


def test_cost_uses_one_millisecond_samples(coarse):
    """S[x^2] = (1/1 ms) integral x^2 dt: a constant signal of 1 over 1.5 s counts 1500 samples."""
    _, ocp, _ = coarse
    assert np.sum(ocp.w_all) / 1e-3 == pytest.approx(1500.0, rel=1e-12)
    assert np.sum(ocp.w_terminal) / 1e-3 == pytest.approx(15.0, rel=1e-9)


def test_warm_resolve_converges_in_three_iterations(coarse):
    _, ocp, sol = coarse
    again = Solver(ocp, warm=True, print_level=0).solve(guess=sol)
    assert again.success and again.iterations <= 3, (again.status, again.iterations)
    # Ipopt tol 1e-6 on the objective scaled by 1e-4 (~4 here): optima agree to ~1e-5 relative
    assert again.objective == pytest.approx(sol.objective, rel=1e-5)


def test_new_weights_reuse_the_nlp(coarse):
    p, ocp, sol = coarse
    solver = Solver(ocp, print_level=0)
    other = solver.solve(p.with_weights(k_theta=100.0), guess=sol)
    assert other.success
    assert other.terms["trunk"] > 0


def test_forward_check_detects_corrupted_excitation(coarse):
    _, _, sol = coarse
    nominal = forward_simulate(sol)
    t_delay = 0.1
    base = __import__("colloc_balance.simulate", fromlist=["excitation_function"]).excitation_function(sol)
    soleus = [m.name for m in sol.ocp.model.muscles].index("soleus")

    def corrupted(t):
        e = base(t).copy()
        if t > t_delay:
            e[soleus] = 1.0  # full soleus excitation: a strong plantarflexion the optimum never asked for
        return e

    bad = forward_simulate(sol, excitation=corrupted)
    early = sol.times <= 0.3
    assert np.nanmax(bad.gap_deg[early]) > 5 * np.nanmax(nominal.gap_deg[early])
    assert np.nanmax(bad.gap_deg[early]) > 1.0


def test_run_case_writes_spec_folder(tmp_path, coarse):
    from colloc_balance.results import write_case

    p, _, sol = coarse
    fwd = forward_simulate(sol)
    summ = write_case(tmp_path, sol, fwd, p.config_hash())
    folder = tmp_path / "set1_com"
    for f in ("summary.json", "trajectories.csv", "states.sto", "joint_angles.mot", "trajectories.png"):
        assert (folder / f).is_file(), f
    data = json.loads((folder / "summary.json").read_text())
    assert data == json.loads(json.dumps(summ, default=float))
    json.loads((folder / "summary.json").read_text(), parse_constant=lambda c: pytest.fail(f"non-strict JSON {c}"))
    for key in ("case", "weights", "solver", "peaks", "effort", "acceptance", "cop"):
        assert key in data
    assert set(data["solver"]) >= {"status", "success", "iterations", "wall_time_s", "objective", "terms"}
    assert set(data["peaks"]) == {"com_cm", "trunk_deg", "hip_flexion_deg", "knee_flexion_deg",
                                  "ankle_dorsiflexion_deg", "ankle_plantarflexion_deg"}
    assert all(v >= 0 for v in data["peaks"].values())
    assert set(data["acceptance"]["forward"]) >= {"accepted", "com_cm", "com_vel_cm_s", "trunk_deg",
                                                  "max_joint_gap_deg"}
    assert data["cop"]["min_m"] >= sol.ocp.model.contact.heel_x_m - 1e-6
    header = (folder / "joint_angles.mot").read_text().splitlines()
    assert header[0] == "joint_angles" and "endheader" in header
    assert not list(tmp_path.glob(".set1_com.*"))  # no temporary folder left behind


@pytest.mark.parametrize("scheme,parameterisation,delay,tendon", [
    ("trapezoidal", "mesh", "quiet_standing", "elastic"),
    ("hermite-simpson", "spline", "free_constant", "elastic"),
    ("hermite-simpson", "mesh", "quiet_standing", "rigid"),
])
def test_problem_variants_solve(scheme, parameterisation, delay, tendon):
    """Every option of the problem file transcribes and converges on a coarse mesh."""
    from colloc_balance.problem import Delay, Excitation

    p = load_problem(PROBLEMS / "set1_trunk.yaml")
    p = replace(p, mesh=Mesh(COARSE_INTERVALS, scheme), excitation=Excitation(parameterisation, 15),
                delay=Delay(0.1, delay), tendon=tendon)
    ocp = build_ocp(p)
    sol = Solver(ocp, print_level=0).solve()
    assert sol.success, sol.status
    n_q, n_m = ocp.model.n_q, ocp.model.n_muscles
    delay_pts = sol.times <= 0.1 + 1e-12
    # the excitation is constant during the neural delay
    np.testing.assert_allclose(sol.excitations[:, delay_pts], sol.excitations[:, [0]] * np.ones(delay_pts.sum()),
                               atol=1e-12)
    if delay == "quiet_standing":
        np.testing.assert_allclose(sol.excitations[:, 0], ocp.standing.excitation, atol=1e-12)
    else:  # free constant: static equilibrium at t = 0 (activation = excitation, no acceleration)
        np.testing.assert_allclose(sol.states[2 * n_q:2 * n_q + n_m, 0], sol.excitations[:, 0], atol=1e-6)
        np.testing.assert_allclose(sol.controls[-n_q:, 0], 0.0, atol=1e-9)
    fwd = forward_simulate(sol)
    # the replayed excitations follow the optimum over the first (100 ms) interval: within 1 deg for
    # Hermite-Simpson (4th order); trapezoidal (2nd order) is measured at 4.2 deg on this coarse mesh
    assert fwd.gap_deg[1] < (1.0 if scheme == "hermite-simpson" else 6.0)


def test_missing_hsl_gives_clear_error(coarse, monkeypatch):
    from colloc_balance import solve as solve_mod

    p, ocp, _ = coarse
    monkeypatch.setattr(solve_mod, "hsl_available", lambda: False)
    ocp2 = replace(ocp, problem=replace(p, solver=replace(p.solver, linear_solver="ma57")))
    with pytest.raises(solve_mod.SolverUnavailable, match="linear_solver is 'ma57'.*mumps"):
        solve_mod.Solver(ocp2)


def test_summary_formats_a_diverged_forward_check():
    from colloc_balance.results import format_summary

    forward = {"accepted": False, "com_cm": None, "com_vel_cm_s": None, "trunk_deg": None,
               "max_joint_gap_deg": None, "interval_max_joint_error_deg": 0.01,
               "time_gap_exceeds_1deg_s": 0.4, "integrator": {"message": "diverged"}}
    colloc = {"accepted": True, "com_cm": 0.0, "com_vel_cm_s": 0.0, "trunk_deg": 0.1}
    summ = {"case": "c", "weights": {"k_x": 1, "k_theta": 0, "k_mu": 0.1},
            "solver": {"status": "Solve_Succeeded", "success": True, "iterations": 3, "wall_time_s": 1.0,
                       "objective": 1.0, "terms": {"com": 1.0}},
            "peaks": {k: 1.0 for k in ("com_cm", "trunk_deg", "hip_flexion_deg", "knee_flexion_deg",
                                       "ankle_dorsiflexion_deg", "ankle_plantarflexion_deg")},
            "effort": {"mean_sum_sq_activation": 0.1}, "cop": {"min_m": 0, "max_m": 0.1, "heel_m": -0.05, "toe_m": 0.2},
            "mesh": {"intervals": 20}, "acceptance": {"collocation": colloc, "forward": forward}}
    text = format_summary(summ)
    assert "REJECTED (x n/a cm" in text and "max joint gap n/a" in text and "diverged" in text


def test_solve_cli_writes_the_case(tmp_path, capsys):
    from colloc_balance.cli import main

    code = main(["solve", str(PROBLEMS / "set1_trunk.yaml"), "--out", str(tmp_path), "--intervals",
                 str(COARSE_INTERVALS), "--print-level", "0"])
    out = capsys.readouterr().out
    summ = json.loads((tmp_path / "set1_trunk" / "summary.json").read_text())
    both = summ["acceptance"]["collocation"]["accepted"] and summ["acceptance"]["forward"]["accepted"]
    assert code == (0 if summ["solver"]["success"] and both else 1)
    assert "acceptance at 20 intervals" in out and "wrote" in out
    assert summ["mesh"]["intervals"] == COARSE_INTERVALS
    assert (tmp_path / "set1_trunk" / "solution.npz").is_file()
