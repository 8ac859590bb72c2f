"""End to end on a coarse mesh: solve, cost terms, warm re-solve, forward re-check, result files."""
from __future__ import annotations

import csv
import json
import os
from dataclasses import replace
from pathlib import Path

import numpy as np
import pytest

from colloc_balance.problem.problem_file import load_problem
from colloc_balance.problem.sections import Mesh
from colloc_balance.verify.simulate import forward_simulate
from colloc_balance.solver.ipopt import Solver
from colloc_balance.transcription.ocp import build_ocp

PROBLEMS = Path(__file__).resolve().parent.parent / "problems"
FIXED_MESH = {"mesh.convergence.enabled": False}  # one mesh: mesh convergence has its own tests (test_refinement.py)
COARSE_INTERVALS = 20  # 75 ms intervals: coarse, yet converges in ~150 iterations (12 needs ~850)


@pytest.fixture(scope="module")
def coarse():
    p = load_problem(PROBLEMS / "set1_com.yaml", FIXED_MESH)
    p = replace(p, mesh=Mesh(COARSE_INTERVALS, "hermite-simpson"))
    ocp = build_ocp(p)
    sol = Solver(ocp, print_level=0).solve()
    return p, ocp, sol


def test_coarse_solve_succeeds(coarse):
    _, _, sol = coarse
    assert sol.success, sol.status
    # the terminal conditions of formulation section 8 hold on the collocation trajectory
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
    assert np.sum(ocp.quad_window_s) / 1e-3 == pytest.approx(1500.0, rel=1e-12)
    assert np.sum(ocp.quad_terminal_s) / 1e-3 == pytest.approx(15.0, rel=1e-9)


def test_warm_resolve_stays_at_the_optimum(coarse):
    """A warm start from the optimum re-converges to it. It re-centres first: with the semi-static
    end one joint speed sits 3e-5 deg/s inside its bound with a tiny multiplier, and the barrier
    problem at the warm start's mu (1e-9) pushes it off and back (22 iterations measured; a
    mu_init of 1e-12 takes 1 iteration here but 3-6x more iterations across weights, the warm
    starts a sweep lives on)."""
    _, ocp, sol = coarse
    again = Solver(ocp, warm=True, print_level=0).solve(guess=sol)
    assert again.success and again.iterations <= 30, (again.status, again.iterations)
    assert again.iterations < sol.iterations / 2
    # Ipopt tol 1e-6 on the objective scaled by 1e-4 (~4 here): optima agree to ~1e-5 relative
    assert again.objective == pytest.approx(sol.objective, rel=1e-5)


def test_new_weights_reuse_the_nlp(coarse):
    """Another weighting solved on the same NLP object (its weights are parameters), started primal-dual from this
    optimum as a sweep's continuation does (103 iterations measured; from the primal point alone it took 237)."""
    p, ocp, sol = coarse
    solver = Solver(ocp, warm=True, print_level=0)
    other = solver.solve(p.with_weights(k_theta=100.0), guess=sol)
    assert other.success
    assert sol.terms["trunk"] == 0.0 and other.terms["trunk"] > 0  # set1_com has no trunk term; 100 gives one
    from colloc_balance.transcription.outcomes import peaks

    assert peaks(other)["trunk_deg"] < peaks(sol)["trunk_deg"]  # the trunk is now priced: it leans less


def test_a_start_of_another_mesh_is_refused_not_dropped(coarse):
    """A start whose NLP has another size cannot warm-start the problem: solving with it raises, naming both
    sizes, instead of silently solving from the default guess under the start's name."""
    from colloc_balance.solver.ipopt import solve_on_mesh

    p, _, sol = coarse
    finer = replace(p, mesh=Mesh(COARSE_INTERVALS + 2, "hermite-simpson"))  # its configuration text is unchanged
    with pytest.raises(ValueError, match=rf"{sol.w.size} variables .* NLP \d+: it comes from another mesh"):
        solve_on_mesh(finer, guess=sol, print_level=0)


def test_forward_check_detects_corrupted_excitation(coarse):
    _, _, sol = coarse
    nominal = forward_simulate(sol)
    t_delay = 0.1
    base = __import__("colloc_balance.verify.simulate", fromlist=["excitation_function"]).excitation_function(sol)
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


def test_open_loop_replay_stops_once_diverged_and_keeps_when_it_left(coarse):
    """Stopped at a 10 deg gap, the replay is the whole replay up to that node, nan after it, and says so."""
    _, _, sol = coarse
    full = forward_simulate(sol)
    part = forward_simulate(sol, stop_gap_deg=10.0)
    assert not part.success and "diverged" in part.message
    done = np.isfinite(part.states[0])
    assert 0 < done.sum() < len(sol.times) and not np.any(done[np.argmin(done):])  # a prefix, then nan
    assert np.nanmax(part.gap_deg) > 10.0
    # same integration up to there (the same steps from the same start)
    np.testing.assert_allclose(part.states[:, done], full.states[:, done], rtol=0, atol=1e-12)
    first = lambda r: r.times[np.where(~(r.gap_deg <= 1.0))[0][0]]  # noqa: E731
    assert first(part) == first(full)


@pytest.fixture(scope="module")
def coarse_checks(coarse):
    from colloc_balance.verify.checks import run_checks

    return run_checks(coarse[2])


def test_semi_static_end_bound_is_active(coarse):
    """The last point's joint speeds are bounded by acceptance.joint_speed_deg_s, and the optimum
    uses the bound (without it the body ends in a crouching motion)."""
    p, ocp, sol = coarse
    n_q = ocp.model.n_q
    end = np.degrees(np.abs(sol.states[n_q:2 * n_q, -1]))
    bound = p.acceptance["joint_speed_deg_s"]
    assert np.all(end <= bound + 1e-6)
    assert np.max(end) == pytest.approx(bound, abs=1e-3)
    # the bound is on the last point only
    assert np.degrees(np.max(np.abs(sol.states[n_q:2 * n_q, :-1]))) > 10 * bound


def test_stabilised_replay_accepts_the_coarse_optimum(coarse, coarse_checks):
    """On the coarse optimum the stabilised replay follows the collocation trajectory (it needs a
    small correction) while the open-loop replay leaves it."""
    from colloc_balance.verify.checks import forward_verdict, open_loop_report

    _, _, sol = coarse
    fv = forward_verdict(sol, coarse_checks.stabilised)
    assert fv["completed"] and fv["accepted"], fv["failed"]
    assert fv["max_joint_gap_deg"] < 1.0 and fv["max_feedback_correction"] < 0.05
    ol = open_loop_report(sol, coarse_checks.open_loop, coarse_checks.stabilised)
    assert ol["leaves_optimum_at_s"] is not None and ol["leaves_optimum_at_s"] < 1.0
    assert 5.0 < ol["growth_rate_1_s"] < 100.0  # the knee-buckling mode
    # no feedback during the neural delay
    delay = sol.times < 0.1 - 1e-9
    assert np.all(coarse_checks.stabilised.correction[:, delay] == 0.0)


def test_stabilised_replay_rejects_a_corrupted_optimum(coarse):
    """An optimum whose excitations are not those the trajectory needs (soleus raised by 0.1 after
    the delay) needs a feedback correction of about that size: the forward verdict rejects it."""
    from dataclasses import replace as dc_replace

    from colloc_balance.verify.checks import forward_verdict
    from colloc_balance.verify.stabilised import stabilised_replay

    _, ocp, sol = coarse
    soleus = [m.name for m in ocp.model.muscles].index("soleus")
    _, _, e_free, _ = ocp.layout.split(sol.w)
    w = sol.w.copy()
    offs = ocp.layout.sizes[0] + ocp.layout.sizes[1]
    e_free = np.array(e_free)
    e_free[soleus] = np.clip(e_free[soleus] + 0.1, 0.01, 1.0)
    w[offs:offs + e_free.size] = e_free.ravel(order="F")
    bad = dc_replace(sol, w=w, excitations=np.array(ocp.outputs(w, ocp.parameters())[2]))
    fv = forward_verdict(bad, stabilised_replay(bad))
    assert not fv["accepted"]
    assert fv["max_feedback_correction"] > 0.05


@pytest.mark.figures
def test_run_case_writes_spec_folder(tmp_path, coarse, coarse_checks):
    from colloc_balance.output.results import write_case

    p, _, sol = coarse
    summ = write_case(tmp_path, sol, coarse_checks, p.config_hash())
    folder = tmp_path / "set1_com"
    for f in ("summary.json", "trajectories.csv", "states.sto", "joint_angles.mot", "trajectories.png",
              "motion.gif", "index.html"):
        assert (folder / f).is_file(), f
    data = json.loads((folder / "summary.json").read_text())
    # the page (the browser test opens it; here its content): verdicts in words, every file linked
    import re

    page = (folder / "index.html").read_text()
    links = set(re.findall(r'href="([^"]+)"', page))
    assert links == {f.name for f in folder.iterdir() if f.name != "index.html"}
    for verdict, d in (("Collocation", data["acceptance"]["collocation"]), ("Forward re-check", data["acceptance"]["forward"])):
        sentence = re.search(rf"<b>{verdict}[^<]*</b>: (.*?)</p>", page).group(1)
        assert ("accepted" in sentence) == d["accepted"] and ("REJECTED" in sentence) == (not d["accepted"])
    assert data["animation"] == {"file": "motion.gif", "written": True}
    assert f"{data['peaks']['trunk_deg']:.2f}" in page
    assert data == json.loads(json.dumps(summ, default=float))
    json.loads((folder / "summary.json").read_text(), parse_constant=lambda c: pytest.fail(f"non-strict JSON {c}"))
    for key in ("case", "weights", "solver", "peaks", "effort", "acceptance", "feet", "cop"):
        assert key in data
    assert set(data["solver"]) >= {"status", "success", "iterations", "wall_time_s", "objective", "terms"}
    assert data["solver"]["compiled"] is False  # solver.compile is off by default
    assert set(data["peaks"]) == {"com_cm", "trunk_deg", "hip_flexion_deg", "knee_flexion_deg",
                                  "ankle_dorsiflexion_deg", "ankle_plantarflexion_deg"}
    assert all(v >= 0 for v in data["peaks"].values())
    acc = data["acceptance"]
    assert set(acc["collocation"]) >= {"accepted", "com_cm", "com_vel_cm_s", "trunk_deg", "max_joint_speed_deg_s"}
    assert set(acc["forward"]) >= {"accepted", "com_cm", "com_vel_cm_s", "trunk_deg", "max_joint_speed_deg_s",
                                   "max_joint_gap_deg", "max_feedback_correction"}
    assert set(acc["open_loop"]) >= {"leaves_optimum_at_s", "growth_rate_1_s", "max_joint_gap_deg"}
    assert set(data["feet"]) >= {"fy_min_N", "fy_max_N", "body_weight_N", "max_friction_ratio"}
    assert data["feet"]["fy_min_N"] < data["feet"]["body_weight_N"] < data["feet"]["fy_max_N"]
    by_muscle = acc["forward"]["feedback_correction_by_muscle"]
    assert len(by_muscle) == sol.ocp.model.n_muscles
    assert max(v["max"] for v in by_muscle.values()) == pytest.approx(acc["forward"]["max_feedback_correction"])
    header_csv = (folder / "trajectories.csv").read_text().splitlines()[0].split(",")
    assert "feedback_max_abs" in header_csv and "feedback_soleus" in header_csv
    assert "forward_knee_flexion_deg" in header_csv and "open_loop_knee_flexion_deg" in header_csv
    assert data["cop"]["min_m"] >= sol.ocp.model.contact.heel_x_m - 1e-6
    from colloc_balance.output.report import markdown_table

    row = markdown_table({"set1_com": data}).splitlines()[2].split("|")
    assert row[-3].strip() == f"{acc['forward']['max_feedback_correction']:.3f}"
    assert row[-2].strip() == f"{data['feet']['fy_min_N']:.0f}/{data['feet']['fy_max_N']:.0f}"
    header = (folder / "joint_angles.mot").read_text().splitlines()
    assert header[0] == "joint_angles" and "endheader" in header
    _states_sto_holds_values_and_speeds(folder, sol)
    assert not list(tmp_path.glob(".set1_com.*"))  # no temporary folder left behind
    from test_docs_reference import documented_in_outputs

    assert data["format"] == "colloc_balance.summary/1"
    assert documented_in_outputs(list(data) + [f.name for f in folder.iterdir()]) == [], \
        "docs/reference/outputs.md misses these summary fields or files"


@pytest.mark.opensim
def test_opensim_poses_gait2392_from_states_sto_with_our_com_and_its_velocity(tmp_path, coarse, coarse_checks,
                                                                             gait2392_osim):
    """The exported motion, read by OpenSim onto the full gait2392 (every coordinate's value and speed from
    states.sto): its whole-body CoM relative to the platform moves as ours does (trajectories.csv), and so does its
    velocity. Measured 0.0024 cm and 0.047 cm/s apart (CoM excursion 2.8 cm, velocity 28 cm/s): the sagittal model
    lumps the legs about a level ankle axis where gait2392's is oblique (formulation section 3); a wrong sign or a
    missing speed would be centimetres off."""
    from colloc_balance.opensim.bridge import run_task
    from colloc_balance.output.results import write_case

    p, _, sol = coarse
    write_case(tmp_path, sol, coarse_checks, p.config_hash(), figures=False)
    folder = tmp_path / "set1_com"
    out = run_task("sto_kinematics", {"osim": str(gait2392_osim), "sto": str(folder / "states.sto")})
    with (folder / "trajectories.csv").open() as fh:
        rows = list(csv.DictReader(fh))
    ours = {k: np.array([float(r[k]) for r in rows])
            for k in ("time_s", "com_x_cm", "com_vel_cm_s", "platform_x_m", "platform_v_m_s")}
    np.testing.assert_allclose(out["time"], ours["time_s"], rtol=0, atol=1e-9)
    along = out["com"][:, 0] - ours["platform_x_m"]
    np.testing.assert_allclose(100 * (along - along[0]), ours["com_x_cm"], rtol=0, atol=0.01)
    np.testing.assert_allclose(100 * (out["com_velocity"][:, 0] - ours["platform_v_m_s"]), ours["com_vel_cm_s"],
                               rtol=0, atol=0.2)


def _states_sto_holds_values_and_speeds(folder, sol):
    """states.sto: every gait2392 coordinate's value and speed and every activation; the speeds are those of
    trajectories.csv (a leg joint: ours with OpenSim's sign; the pelvis tilt: the HAT's rate), to the files' 10
    digits."""
    lines = (folder / "states.sto").read_text().splitlines()
    names = lines[lines.index("endheader") + 1].split("\t")
    sto = np.loadtxt(lines[lines.index("endheader") + 2:], delimiter="\t", ndmin=2)
    col = {n: sto[:, i] for i, n in enumerate(names)}
    with (folder / "trajectories.csv").open() as fh:
        rows = list(csv.DictReader(fh))
    csv_col = {k: np.array([float(r[k]) for r in rows]) for k in ("knee_flexion_speed_deg_s", "trunk_vel_deg_s")}
    knee = next(j for j in sol.ocp.model.joints if j.coordinate == "knee_flexion")
    for side in ("r", "l"):
        np.testing.assert_allclose(col[f"/jointset/knee_{side}/knee_angle_{side}/speed"],
                                   knee.opensim_sign * np.radians(csv_col["knee_flexion_speed_deg_s"]),
                                   rtol=1e-8, atol=1e-8)
    np.testing.assert_allclose(col["/jointset/ground_pelvis/pelvis_tilt/speed"],
                               sol.ocp.model.hat_forward_sign * np.radians(csv_col["trunk_vel_deg_s"]),
                               rtol=1e-7, atol=1e-7)
    values = [n for n in names if n.endswith("/value")]
    assert len(values) > 3 and [n.replace("/value", "/speed") for n in values] == \
        [n for n in names if n.endswith("/speed")]
    assert sum(n.endswith("/activation") for n in names) == 2 * sol.ocp.model.n_muscles  # both legs


@pytest.mark.parametrize("scheme,parameterisation,delay,tendon", [
    ("trapezoidal", "mesh", "quiet_standing", "elastic"),
    ("hermite-simpson", "spline", "free_constant", "elastic"),
    ("hermite-simpson", "mesh", "quiet_standing", "rigid"),
])
def test_problem_variants_solve(scheme, parameterisation, delay, tendon):
    """Every option of the problem file transcribes and converges on a coarse mesh."""
    from colloc_balance.problem.sections import Delay, Excitation

    p = load_problem(PROBLEMS / "set1_trunk.yaml", FIXED_MESH)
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
    # the stabilised replay runs on every variant (its own interpolant per scheme, no tendon states
    # with a rigid tendon, the spline's excitations). Trapezoidal collocation on 75 ms intervals is
    # too coarse to be a solution of the dynamics, and the verdict says so (measured: a correction of
    # 2.8 and a 90 deg gap before the integration gave up; 0.033 and 0.41 deg at 50 intervals).
    from colloc_balance.verify.checks import forward_verdict
    from colloc_balance.verify.stabilised import stabilised_replay

    stab = stabilised_replay(sol)
    assert stab.states.shape == sol.states.shape
    verdict = forward_verdict(sol, stab)
    if scheme == "hermite-simpson":
        assert stab.tracking.success, stab.tracking.message
        assert stab.max_correction < 0.05 and stab.max_joint_gap_deg < 1.0
    else:
        assert not verdict["accepted"] and stab.max_correction > 0.05


def test_missing_hsl_gives_clear_error(coarse, monkeypatch):
    from colloc_balance.solver import ipopt as solve_mod

    p, ocp, _ = coarse
    monkeypatch.setattr(solve_mod, "hsl_available", lambda: False)
    ocp2 = replace(ocp, problem=replace(p, solver=replace(p.solver, linear_solver="ma57")))
    with pytest.raises(solve_mod.SolverUnavailable, match="linear_solver is 'ma57'.*mumps"):
        solve_mod.Solver(ocp2)


def test_summary_formats_a_diverged_forward_check():
    from colloc_balance.output.terminal import format_summary
    from colloc_balance.verify.checks import verdict

    limits = {"com_cm": 0.5, "com_vel_cm_s": 1.0, "trunk_deg": 1.0, "max_joint_speed_deg_s": 3.0,
              "max_joint_gap_deg": 1.0, "max_feedback_correction": 0.05}
    forward = verdict({k: None for k in limits}, limits)
    forward.update(completed=False, message="diverged at t = 0.400 s", max_feedback_correction_muscle="soleus",
                   max_feedback_correction_time_s=0.4, median_feedback_correction=None)
    colloc = verdict({"com_cm": 0.0, "com_vel_cm_s": 0.0, "trunk_deg": 0.1, "max_joint_speed_deg_s": 2.0},
                     {k: limits[k] for k in ("com_cm", "com_vel_cm_s", "trunk_deg")} | {"max_joint_speed_deg_s": 2.0})
    summ = {"case": "c", "weights": {"k_x": 1, "k_theta": 0, "k_mu": 0.1},
            "solver": {"status": "Solve_Succeeded", "success": True, "iterations": 3, "wall_time_s": 1.0,
                       "objective": 1.0, "terms": {"com": 1.0}},
            "peaks": {k: 1.0 for k in ("com_cm", "trunk_deg", "hip_flexion_deg", "knee_flexion_deg",
                                       "ankle_dorsiflexion_deg", "ankle_plantarflexion_deg")},
            "effort": {"mean_sum_sq_activation": 0.1, "measure": "activation_squared", "mean_effort_measure": 0.1},
            "cop": {"min_m": 0, "max_m": 0.1, "heel_m": -0.05, "toe_m": 0.2},
            "feet": {"fy_min_N": 500.0, "fy_max_N": 900.0, "body_weight_N": 737.0, "max_friction_ratio": 0.3},
            "mesh": {"intervals": 20},
            "acceptance": {"collocation": colloc, "forward": forward,
                           "open_loop": {"leaves_optimum_at_s": 0.4, "growth_rate_1_s": 16.0,
                                         "mean_growth_rate_1_s": 15.0, "max_joint_gap_deg": None},
                           "per_interval": {"max_joint_error_deg": 0.01}}}
    text = format_summary(summ)
    assert "forward (stabilised replay): REJECTED by com_cm n/a" in text
    assert "largest joint gap n/a" in text and "diverged" in text
    assert "collocation (20 intervals): ACCEPTED by max_joint_speed_deg_s 2 <= 2" in text


def test_solve_cli_writes_the_case(tmp_path, capsys):
    from colloc_balance.cli import main

    code = main(["solve", str(PROBLEMS / "set1_trunk.yaml"), "--out", str(tmp_path), "--set", "mesh.convergence.enabled=false", "--intervals",
                 str(COARSE_INTERVALS), "--print-level", "0"])
    out = capsys.readouterr().out
    summ = json.loads((tmp_path / "set1_trunk" / "summary.json").read_text())
    both = summ["acceptance"]["collocation"]["accepted"] and summ["acceptance"]["forward"]["accepted"]
    assert code == (0 if summ["solver"]["success"] and both else 1)
    assert "collocation (20 intervals): " in out and "forward (stabilised replay): " in out and "wrote" in out
    assert summ["mesh"]["intervals"] == COARSE_INTERVALS
    assert (tmp_path / "set1_trunk" / "solution.npz").is_file()


@pytest.mark.figures
def test_a_failed_animation_is_recorded_and_the_case_kept(tmp_path, coarse, coarse_checks, monkeypatch):
    from colloc_balance.output import results

    def broken(sol, path):
        raise RuntimeError("no drawing today")
    monkeypatch.setattr(results, "write_animation", broken)
    p, _, sol = coarse
    results.write_case(tmp_path, sol, coarse_checks, p.config_hash())
    data = json.loads((tmp_path / "set1_com" / "summary.json").read_text())
    assert data["animation"] == {"file": "motion.gif", "written": False, "error": "RuntimeError: no drawing today"}
    assert not (tmp_path / "set1_com" / "motion.gif").exists()
    assert "motion.gif" not in (tmp_path / "set1_com" / "index.html").read_text()


def test_a_case_whose_problem_file_changed_since_is_refused_not_read_as_another_nlp(tmp_path, coarse):
    """``load_case`` (robustness, reports, ``--start-from``) re-transcribes a folder from its problem file: read as it
    was solved it gives the same objective; once the file (or a file it extends) resolves to another configuration
    the folder is refused, naming it, instead of reading its vectors as another NLP's."""
    import yaml

    from colloc_balance.studies.case import load_case

    _, _, sol = coarse
    f = tmp_path / "mine.yaml"
    f.write_text(yaml.safe_dump({"extends": str(PROBLEMS / "set1_com.yaml"),
                                 "mesh": {"intervals": COARSE_INTERVALS, "convergence": {"enabled": False}}}))
    problem = load_problem(f)
    folder = tmp_path / "set1_com"
    folder.mkdir()
    (folder / "summary.json").write_text(json.dumps({"problem_file": str(f), "overrides": {}, "case": "set1_com",
                                                     "config_hash": problem.config_hash(),
                                                     "solver": {"status": sol.status}}))
    np.savez(folder / "solution.npz", w=sol.w, lam_g=sol.lam_g, lam_x=sol.lam_x, nodes_s=sol.ocp.nodes)
    assert load_case(folder).objective == pytest.approx(sol.objective, rel=1e-12)
    f.write_text(f.read_text() + "weights: {k_x: 10.0, k_theta: 0.0, k_mu: 0.005}\n")  # another objective
    with pytest.raises(ValueError, match=r"set1_com: its problem .*mine.yaml.* is not the one it was solved with"):
        load_case(folder)


def test_robustness_replays_on_the_profiles_a_user_names_read_onto_the_cases_own(tmp_path, coarse, capsys):
    """``robustness CASE --profile KEYS``: each profile is the case's own perturbation with those keys changed (the
    displacement and onset kept), replayed like the built-in variations and labelled by its peaks; with
    ``--profile`` alone the -/+ variations are not run; a bad key is refused naming the flag and the key."""
    import yaml

    from colloc_balance.cli import main
    from colloc_balance.problem import perturbation as pert
    from colloc_balance.problem.platform_keys import profile_of
    from colloc_balance.problem.sections import ProblemFileError
    from colloc_balance.verify.robustness import profile_label

    p, _, sol = coarse
    other, spec = profile_of(p, {"peak_acceleration_g": 0.3, "peak_velocity_cm_s": 30})
    assert isinstance(other, pert.RampHold) and spec["peak_acceleration_g"] == 0.3
    assert other.peak_acceleration_m_s2 == pytest.approx(0.3 * pert.G0) and other.peak_velocity_m_s == 0.3
    assert (other.displacement_m, other.onset_s, other.direction) == (p.perturbation.displacement_m,
                                                                       p.perturbation.onset_s, p.perturbation.direction)
    assert profile_label(other) == "0.3 g, 30 cm/s"
    assert profile_label(profile_of(p, {"displacement_cm": 8})[0]) == "0.4 g, 35 cm/s, 8 cm"
    assert isinstance(profile_of(p, {"type": "none"})[0], pert.Still)
    with pytest.raises(ProblemFileError, match=r"--profile x: key 'perturbation.peak_accel'"):
        profile_of(p, {"peak_accel": 0.3}, "--profile x")

    f = tmp_path / "mine.yaml"
    f.write_text(yaml.safe_dump({"extends": str(PROBLEMS / "set1_com.yaml"),
                                 "mesh": {"intervals": COARSE_INTERVALS, "convergence": {"enabled": False}}}))
    folder = tmp_path / "set1_com"
    folder.mkdir()
    (folder / "summary.json").write_text(json.dumps({"problem_file": str(f), "overrides": {}, "case": "set1_com",
                                                     "config_hash": load_problem(f).config_hash(),
                                                     "solver": {"status": sol.status}}))
    np.savez(folder / "solution.npz", w=sol.w, lam_g=sol.lam_g, lam_x=sol.lam_x, nodes_s=sol.ocp.nodes)
    assert main(["robustness", str(folder), "--profile", "peak_acceleration_g=0.3,peak_velocity_cm_s=30"]) == 0
    out = json.loads((folder / "robustness.json").read_text())
    assert [(r["replay"], r["profile"]) for r in out["replays"]] == [
        ("open_loop", "optimised"), ("stabilised", "optimised"),
        ("open_loop", "0.3 g, 30 cm/s"), ("stabilised", "0.3 g, 30 cm/s")]
    assert out["variation"] is None and out["profiles"][0]["peak_velocity_cm_s"] == 30
    mine = out["replays"][3]
    assert mine["profile_peak_acceleration_g"] == pytest.approx(0.3) and mine["profile_peak_velocity_cm_s"] == 30
    # the replay ran on the named profile, not the optimised one: the same law, another platform, another motion
    assert abs(mine["peaks"]["com_cm"] - out["replays"][1]["peaks"]["com_cm"]) > 1e-3
    assert "0.3 g, 30 cm/s" in capsys.readouterr().out
    elsewhere, own_text = tmp_path / "replays", (folder / "robustness.json").read_text()
    assert main(["robustness", str(folder), "--profile", "peak_acceleration_g=0.3", "--out", str(elsewhere)]) == 0
    assert json.loads((elsewhere / "set1_com" / "robustness.json").read_text())["profiles"][0][
        "peak_acceleration_g"] == 0.3 and (elsewhere / "set1_com" / "robustness.csv").exists()
    assert (folder / "robustness.json").read_text() == own_text  # the case folder's own left as it was
    assert main(["robustness", str(folder), "--profile", "peak_accel=0.3"]) == 2
    assert "--profile peak_accel=0.3: key 'perturbation.peak_accel'" in capsys.readouterr().err


def test_without_figures_every_data_file_and_the_page_are_written_and_the_setting_is_checked(
        tmp_path, coarse, coarse_checks, monkeypatch):
    """``--no-figures`` (COLLOC_BALANCE_FIGURES=none): the data files, the summary and a page whose every link
    resolves, no figure and no animation, and the summary says the animation was skipped; a value other than all
    or none is refused, naming the variable."""
    from conftest import assert_page_resolves

    from colloc_balance.cli import build_parser, main
    from colloc_balance.output import results

    p, _, sol = coarse
    monkeypatch.setenv(results.FIGURES_ENV, "none")
    results.write_case(tmp_path, sol, coarse_checks, p.config_hash())
    folder = tmp_path / "set1_com"
    files = {f.name for f in folder.iterdir()}
    assert {"summary.json", "trajectories.csv", "states.sto", "joint_angles.mot", "index.html"} <= files
    assert not {f for f in files if f.endswith((".png", ".gif"))}
    data = json.loads((folder / "summary.json").read_text())
    assert data["animation"]["written"] is False and "--no-figures" in data["animation"]["skipped"]
    assert_page_resolves(folder / "index.html")
    monkeypatch.setenv(results.FIGURES_ENV, "some")
    with pytest.raises(ValueError, match="COLLOC_BALANCE_FIGURES='some'.*all or none"):
        results.figures_wanted()
    # the command line's flag sets the environment its workers inherit (here: an error before any solve)
    monkeypatch.setenv(results.FIGURES_ENV, "all")
    for command in ("solve", "sweep", "sensitivity", "population", "continue"):
        assert "--no-figures" in build_parser()._subparsers._group_actions[0].choices[command].format_help()
    assert main(["solve", str(tmp_path / "absent.yaml"), "--no-figures"]) == 2
    assert os.environ[results.FIGURES_ENV] == "none"
    # a bad setting stops the command before it solves anything, naming the variable
    monkeypatch.setenv(results.FIGURES_ENV, "some")
    problem = Path(__file__).resolve().parent.parent / "problems" / "set1_com.yaml"
    assert main(["solve", str(problem), "--out", str(tmp_path / "bad")]) == 2
    assert not (tmp_path / "bad").exists() or not any((tmp_path / "bad").iterdir())


def test_the_margin_of_stability_is_the_extrapolated_coms_distance_to_the_nearer_edge_of_the_feet(coarse):
    """Hof's margin on the 2D model: the sole line from heel to toe; at quiet standing (at rest) the margin is
    the CoM's distance to the nearer edge; a velocity that carries the extrapolated CoM 1 cm past the toes gives
    -1 cm there and the time it left; the outcome words follow the end criteria first, then the feet."""
    from colloc_balance.dynamics.contact import support_interval_m
    from colloc_balance.studies.case import robustness_line
    from colloc_balance.verify.robustness import _outcome, margin_of_stability, outcome_of
    from colloc_balance.verify.stabilised import stabilised_replay

    p, ocp, sol = coarse
    c = ocp.model.contact
    rear, front = support_interval_m(ocp.model)
    assert (rear, front) == pytest.approx((ocp.model.root_offset_m[0] + c.heel_x_m, ocp.model.root_offset_m[0] + c.toe_x_m))
    mos = margin_of_stability(sol, sol.times, sol.states, sol.signals)
    x0 = ocp.com0_x_m
    assert rear < x0 < front  # quiet standing balances only with the CoM over the feet
    assert mos["margin_cm"][0] == pytest.approx(100 * min(front - x0, x0 - rear), abs=1e-6)
    assert 0.85 < mos["pendulum_length_m"] < 1.05  # gait2392's CoM height above the sole (0.96 m)
    assert mos["left_support_s"] is None and mos["min_margin_cm"] > 0  # the optimum stays over its feet
    sig = {k: np.array(v, float) for k, v in sol.signals.items()}
    j = len(sol.times) // 2
    sig["xdot_cm_s"][j] = (100 * (front - x0) + 1.0 - sig["x_cm"][j]) * mos["omega0_1_s"]
    bad = margin_of_stability(sol, sol.times, sol.states, sig)
    assert bad["margin_cm"][j] == pytest.approx(-1.0, abs=1e-9) and bad["left_support_s"] == sol.times[j]
    assert bad["min_margin_cm"] == pytest.approx(-1.0, abs=1e-9)
    assert [outcome_of(True, True, 0.5), outcome_of(False, True, 0.5), outcome_of(False, False, None),
            outcome_of(False, True, None)] == ["stands", "falls", "falls", "does_not_settle"]
    # one replay as the robustness report words it: the stabilised optimum stands on its own profile
    row = _outcome(sol, "stabilised", "optimised", p.perturbation, stabilised_replay(sol))
    assert row["outcome"] == "stands" and row["margin_of_stability"]["min_margin_cm"] > 0
    assert robustness_line(row).split()[:3] == ["stabilised", "optimised", "stands"]
    fell = {**row, "outcome": "falls", "standing": False, "completed": False, "stopped_s": 0.64}
    assert "falls: the replay stopped at 0.64 s" in robustness_line(fell)
