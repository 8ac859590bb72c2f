"""Mesh convergence: where the mesh is refined, how a solution is carried to another mesh, the
extrapolated limits, the problem-file keys, and a converged solve that a twice-as-fine mesh confirms."""
from __future__ import annotations

from dataclasses import replace
from pathlib import Path

import numpy as np
import pytest

from colloc_balance.problem.problem_file import load_problem
from colloc_balance.problem.sections import Convergence, ProblemFileError
from colloc_balance.solver import refinement, refinement_rules
from colloc_balance.solver.refinement import agreement, extrapolate, solve_converged
from colloc_balance.solver.carry_over import carry_over
from colloc_balance.solver.refinement_rules import interval_indicator, refined_nodes

PROBLEMS = Path(__file__).resolve().parent.parent / "problems"
#: small enough for CI: set1_trunk on 12 intervals of a 1.5 s window (~3 s a solve)
SMALL_INTERVALS = 12


def test_refined_nodes_split_the_worst_intervals_and_keep_the_old_nodes():
    nodes = np.linspace(0.0, 1.0, 6)  # 5 intervals of 0.2 s
    ind = np.array([0.0, 0.8, 0.2, 0.4, 0.05])
    new = refined_nodes(nodes, ind, split=4, min_interval_s=1e-3)
    assert set(np.round(nodes, 12)) <= set(np.round(new, 12))
    counts = [int(np.sum((new > a + 1e-12) & (new < b - 1e-12))) + 1 for a, b in zip(nodes[:-1], nodes[1:])]
    # tau = 0.8 / 4 = 0.2: the worst interval into 4, 0.4 into 2, 0.2 and below left alone
    assert counts == [1, 4, 1, 2, 1]
    assert np.allclose(np.diff(new[1:6]), 0.05)


def test_each_round_splits_at_least_the_asked_share_of_the_intervals():
    """One dominant interval must not be the only one split: a quarter of the intervals are split."""
    nodes = np.linspace(0.0, 1.0, 9)  # 8 intervals
    ind = np.array([1.0, 0.01, 0.02, 0.03, 0.04, 0.05, 0.06, 0.0])
    only_worst = refined_nodes(nodes, ind, split=4, min_interval_s=1e-3)
    assert len(only_worst) - len(nodes) == 3  # the worst into 4, nothing else
    broad = refined_nodes(nodes, ind, split=4, min_interval_s=1e-3, min_fraction=0.25)
    counts = [int(np.sum((broad > a + 1e-12) & (broad < b - 1e-12))) + 1 for a, b in zip(nodes[:-1], nodes[1:])]
    assert counts[0] == 4 and sum(c > 1 for c in counts) >= 2 and counts[-1] == 1  # 7 positive -> >= 2 split
    assert counts[6] >= 2 and counts[1] == 1


def test_refined_nodes_respect_the_shortest_interval():
    from colloc_balance.solver.refinement_rules import split_nodes

    nodes = np.array([0.0, 0.002, 1.0])
    new = refined_nodes(nodes, np.array([1.0, 1e-6]), split=8, min_interval_s=1e-3)
    assert len(new) == 4 and np.isclose(new[1], 0.001)
    # an interval the indicator points at that cannot be split any more is counted as blocked
    same, blocked = split_nodes(np.array([0.0, 0.0015, 1.0]), np.array([1.0, 1e-6]), split=4, min_interval_s=1e-3)
    assert len(same) == 3 and blocked == 1


def test_a_refinement_past_max_intervals_keeps_the_neediest_splits():
    """10 intervals asking for 4 + 3 + 2 + 2 parts (17 intervals) under a cap of 16: the 4-part interval and the
    3-part one keep their splits, the 2-part interval with the larger indicator gets the last one, the fourth
    stays whole; the old nodes stay nodes and the cap holds exactly."""
    from colloc_balance.solver.refinement_rules import cap_refinement

    nodes = np.linspace(0.0, 1.0, 11)
    asked = {2: 4, 5: 3, 7: 2, 8: 2}
    new = [nodes[0]]
    for k, (a, b) in enumerate(zip(nodes[:-1], nodes[1:])):
        n = asked.get(k, 1)
        new.extend(a + (b - a) * np.arange(1, n) / n)
        new.append(b)
    indicator = np.zeros(10)
    indicator[[2, 5, 7, 8]] = [1.0, 0.8, 0.3, 0.5]
    capped, cut = cap_refinement(nodes, np.array(new), indicator, max_intervals=16)
    counts = [int(np.sum((capped > a + 1e-12) & (capped < b - 1e-12))) + 1 for a, b in zip(nodes[:-1], nodes[1:])]
    assert len(capped) - 1 == 16 and cut == 1
    assert counts == [1, 1, 4, 1, 1, 3, 1, 1, 2, 1]
    assert set(np.round(nodes, 12)) <= set(np.round(capped, 12))
    same, none_cut = cap_refinement(nodes, np.array(new), indicator, max_intervals=17)  # within the cap: unchanged
    assert none_cut == 0 and np.array_equal(same, np.array(new))


def test_extrapolate_recovers_the_limit_of_a_geometric_sequence():
    limit, rho = 10.0, 0.25
    values = [limit + 3.0 * rho ** k for k in range(4)]
    est = extrapolate(values, [50, 100, 200, 400])
    assert est["limit"] == pytest.approx(limit, rel=1e-12)
    assert est["order"] == pytest.approx(2.0, rel=1e-12)  # rho = 2^-2 per doubling
    assert est["remaining_error"] == pytest.approx(3.0 * rho ** 3, rel=1e-9)
    assert extrapolate(values[:2], [50, 100])["limit"] is None
    assert extrapolate([1.0, 2.0, 4.0], [1, 2, 3])["limit"] is None  # growing differences: no estimate


def test_agreement_uses_each_tolerance():
    conv = Convergence(enabled=True)
    peaks = {k: 10.0 for k in ("com_cm", "trunk_deg", "hip_flexion_deg", "knee_flexion_deg",
                               "ankle_dorsiflexion_deg", "ankle_plantarflexion_deg")}
    a = {"objective": 1000.0, "peaks": peaks}
    assert agreement(a, {"objective": 1004.0, "peaks": dict(peaks, hip_flexion_deg=10.09)}, conv)[0]
    assert not agreement(a, {"objective": 1006.0, "peaks": peaks}, conv)[0]
    assert not agreement(a, {"objective": 1000.0, "peaks": dict(peaks, com_cm=10.03)}, conv)[0]
    assert not agreement(a, {"objective": 1000.0, "peaks": dict(peaks, knee_flexion_deg=9.85)}, conv)[0]


def test_convergence_keys_are_validated(tmp_path):
    f = tmp_path / "p.yaml"
    f.write_text(f"extends: {PROBLEMS / 'set1_com.yaml'}\nmesh: {{convergence: {{enabled: true, split: 1}}}}\n")
    with pytest.raises(ProblemFileError, match=r"mesh\.convergence\.split"):
        load_problem(f)
    f.write_text(f"extends: {PROBLEMS / 'set1_com.yaml'}\nmesh: {{convergence: {{peak_tol: 0.1}}}}\n")
    with pytest.raises(ProblemFileError, match=r"mesh\.convergence\.peak_tol"):
        load_problem(f)
    for key, bad in (("resolved_at_min_interval", 1), ("refine_by", "everywhere"), ("refined_start", "warm")):
        f.write_text(f"extends: {PROBLEMS / 'set1_com.yaml'}\nmesh: {{convergence: {{{key}: {bad}}}}}\n")
        with pytest.raises(ProblemFileError, match=rf"mesh\.convergence\.{key}"):
            load_problem(f)
    f.write_text(f"extends: {PROBLEMS / 'set1_com.yaml'}\nmesh: {{convergence: {{enabled: false}}}}\n")
    assert not load_problem(f).mesh.convergence.enabled
    f.write_text(f"extends: {PROBLEMS / 'set1_com.yaml'}\nmesh: {{convergence: false}}\n")  # one spelling only
    with pytest.raises(ProblemFileError, match=r"did you mean mesh\.convergence\.enabled: false"):
        load_problem(f)


def test_shipped_problems_converge_by_default():
    assert load_problem(PROBLEMS / "set2_cond4.yaml").mesh.convergence.enabled


@pytest.fixture(scope="module")
def small():
    from colloc_balance.solver.solve import solve

    p = load_problem(PROBLEMS / "set1_trunk.yaml").with_intervals(SMALL_INTERVALS)
    p = replace(p, mesh=replace(p.mesh, convergence=Convergence(enabled=False)))
    return p, solve(p, print_level=0)


def test_carry_over_to_the_same_mesh_is_exact(small):
    """The primal-dual start carried to the same mesh is the optimum itself: Ipopt accepts it at once."""
    from colloc_balance.solver.ipopt import Solver

    p, sol = small
    g = carry_over(sol, sol.ocp)
    # node values are copied; a midpoint state is read off the Hermite interpolant, which it equals up to its
    # defect's residual (Ipopt's constraint tolerance, 1e-6; measured 8e-8)
    assert np.allclose(g.w, sol.w, rtol=0, atol=1e-6)
    assert np.allclose(g.lam_g, sol.lam_g, rtol=1e-9, atol=1e-12)
    assert np.allclose(g.lam_x, sol.lam_x, rtol=1e-9, atol=1e-12)
    again = Solver(sol.ocp, warm=True, print_level=0).solve(p, g)
    assert again.success and again.iterations <= 3
    assert again.objective == pytest.approx(sol.objective, rel=1e-8)


def test_a_carried_spline_that_leaves_its_bounds_at_the_new_points_is_projected_back():
    """Three muscles' splines on 15 knots: one dips below 0.01 between its knots (its first coefficient, the
    delay's excitation, on that bound), one rises above 1, one stays inside. At 96 new points the first two are
    projected inside the bounds; their values at the 24 old points move less than with every coefficient clipped
    into the bounds (a spline inside them too: the B-splines are non-negative and sum to one); the third keeps its
    coefficients exactly."""
    from colloc_balance.solver.carry_over import spline_within_bounds
    from colloc_balance.transcription.spline import design_matrix

    knots = np.linspace(0.1, 1.5, 15)
    b_old, b_new = (design_matrix(knots, np.linspace(0.1, 1.5, n + 1)[1:]) for n in (24, 96))
    full = np.full((3, 15), 0.3)
    full[0, 0], full[0, 4], full[1, 9], full[2, 6] = 0.01, -0.25, 1.4, 0.9
    lo, hi = 0.01, 1.0
    before = b_new @ full.T
    assert before[:, 0].min() < lo - 1e-3 and before[:, 1].max() > hi + 1e-3 and lo < before[:, 2].min()
    out = spline_within_bounds(full[:, 0], full[:, 1:], b_old, b_new, (lo, hi))
    np.testing.assert_array_equal(out[2], full[2, 1:])
    after = b_new @ np.hstack([full[:, :1], out]).T
    assert lo - 1e-9 <= after.min() and after.max() <= hi + 1e-9  # SLSQP meets its rows to ~1e-12
    clipped = np.hstack([full[:, :1], np.clip(full[:, 1:], lo + 1e-4, hi - 1e-4)])
    for m in (0, 1):
        moved = np.linalg.norm(b_old @ (np.r_[full[m, 0], out[m]] - full[m]))
        assert 0 < moved < np.linalg.norm(b_old @ (clipped[m] - full[m]))


def test_indicator_is_zero_during_the_delay_and_points_at_the_burst(small):
    _, sol = small
    ind = interval_indicator(sol)
    t_delay = sol.problem.delay.duration_s
    assert np.all(ind[sol.ocp.nodes[1:] <= t_delay + 1e-12] == 0.0)
    assert ind.max() > 0


@pytest.mark.slow(seconds=30)
def test_converged_mesh_agrees_with_a_mesh_twice_as_fine(small):
    """The verdict of the loop holds up: bisecting every interval of the final mesh changes the objective
    and every peak by less than the tolerances."""
    from colloc_balance.transcription.outcomes import peaks
    from colloc_balance.solver.solve import solve

    p, _ = small
    # far looser than the shipped tolerances (0.5 %, 0.1 deg, 0.02 cm), to stay within CI's time: the same loop
    # and the same test, ending on 24 intervals (12 and 24 differ by 4.8 %, 0.66 deg, 0.41 cm) and checked against
    # 48. The shipped tolerances are checked this way on two of the study's cases (set1_trunk, set3_high_cond2) by
    # benchmarks/mesh_convergence.py --twice (100 -> 200 intervals: 0.03-0.09 %, under 0.03 deg)
    conv = Convergence(enabled=True, objective_rel_tol=0.06, peak_deg_tol=1.0, peak_cm_tol=0.5)
    sol = solve_converged(replace(p, mesh=replace(p.mesh, convergence=conv)), print_level=0, log=lambda *a: None)
    mc = sol.mesh_convergence
    assert sol.success and mc["converged"], mc["reason"]
    assert len(mc["history"]) == 2 and mc["history"][-1]["intervals"] == 2 * SMALL_INTERVALS
    nodes = sol.ocp.nodes
    twice = np.sort(np.r_[nodes, 0.5 * (nodes[:-1] + nodes[1:])])
    fine = solve(p.with_nodes(twice), print_level=0, converge=False)
    assert fine.success
    ok, diffs = agreement({"objective": sol.objective, "peaks": peaks(sol)},
                          {"objective": fine.objective, "peaks": peaks(fine)}, conv)
    assert ok, diffs


def test_report_table_shows_meshes_remaining_errors_and_starts():
    from colloc_balance.output.report import convergence_table

    peaks = {"com_cm": 1.8, "trunk_deg": 28.7, "hip_flexion_deg": 37.3, "knee_flexion_deg": 5.0,
             "ankle_dorsiflexion_deg": 2.1, "ankle_plantarflexion_deg": 9.1}
    summ = {"solver": {"objective": 32900.0},
            "mesh": {"intervals": 246, "min_interval_s": 3.1e-4,
                     "history": [{"intervals": n} for n in (50, 68, 105, 187, 246)],
                     "convergence": {"converged": True, "remaining_error": {"objective": 24.5, "com_cm": 0.001,
                                                                              **{k: 0.02 for k in peaks if k != "com_cm"}}}},
            "starts": {"tried": 2, "succeeded": 2, "chosen": "default guess", "objective_spread_rel": 0.004,
                       "peak_spread": {**{k: 0.0 for k in peaks}, "hip_flexion_deg": 0.6}}}
    fixed = {"solver": {"objective": 100.0}, "mesh": {"intervals": 50, "min_interval_s": 0.03}, "starts": {}}
    table = convergence_table({"set2_cond4": summ, "plain": fixed})
    row = next(line for line in table.splitlines() if line.startswith("| set2_cond4"))
    assert "50 > 68 > 105 > 187 > 246" in row and "| 0.31 |" in row and "| yes |" in row
    assert "| 0.07 |" in row  # 24.5 / 32900 = 0.074 % of the objective remaining
    assert "| 2/2 | default guess | 0.40 | hip_flexion_deg 0.600 |" in row
    assert "| off |" in next(line for line in table.splitlines() if line.startswith("| plain"))


def test_a_mesh_whose_objective_rose_is_also_solved_cold_and_the_lower_kept(monkeypatch):
    """retry_on_rise: the cold solve of the same mesh replaces the carried start's optimum when lower;
    both are recorded and the mesh's cost is the sum of both solves."""
    from types import SimpleNamespace

    from colloc_balance.solver import ipopt, refinement
    from colloc_balance.transcription import outcomes

    nodes = np.linspace(0.0, 1.5, 11)

    def fake(objective, iterations, success=True):
        return SimpleNamespace(ocp=SimpleNamespace(nodes=nodes), objective=objective, iterations=iterations,
                               status="Solve_Succeeded" if success else "Infeasible_Problem_Detected",
                               success=success)
    monkeypatch.setattr(outcomes, "peaks", lambda sol: {"com_cm": sol.objective / 100})
    for cold_objective, cold_ok, keeps in ((90.0, True, "default guess"), (120.0, True, "previous mesh"),
                                           (80.0, False, "previous mesh")):
        monkeypatch.setattr(ipopt, "Solver", lambda ocp, print_level=None, c=(cold_objective, cold_ok): SimpleNamespace(
            solve=lambda problem: fake(c[0], 30, c[1])))
        carried = fake(100.0, 12)
        record = refinement.mesh_record(carried, {"com_cm": 1.0}, [], 2.0, "previous mesh")
        sol, rec = refinement._cold_if_lower(carried, record, None, None, 0, 95.0, log=lambda *_: None)
        assert rec["start"] == keeps
        assert sol.objective == (cold_objective if keeps == "default guess" else 100.0)
        assert rec["other_start"]["start"] == ("previous mesh" if keeps == "default guess" else "default guess")
        assert rec["iterations"] == 42


@pytest.mark.parametrize("share, converged", [(0.3, True), (0.1, False)])
def test_a_round_cut_by_max_intervals_counts_only_when_it_split_enough(monkeypatch, share, converged):
    """A refinement past max_intervals is cut to the cap and solved (not the end of the loop); two agreeing meshes
    then count as converged only when the cut round still split at least min_refined_fraction of the intervals
    the indicator points at. A mesh already at the cap ends the loop, saying so."""
    from types import SimpleNamespace

    from colloc_balance.solver import ipopt, refinement
    from colloc_balance.transcription import ocp as ocp_mod, outcomes
    from colloc_balance.verify import simulate

    nodes = np.linspace(0.0, 1.5, 11)
    n_split = int(round(share * 10))
    finer = np.sort(np.r_[nodes, 0.5 * (nodes[:n_split] + nodes[1:n_split + 1])])  # what the cap leaves
    peaks = {k: 1.0 for k in refinement.PEAK_KEYS}

    def fake(objective, at):
        return SimpleNamespace(ocp=SimpleNamespace(nodes=at), objective=objective, iterations=5,
                               status="Solve_Succeeded", success=True, wall_time_s=1.0)
    monkeypatch.setattr(outcomes, "peaks", lambda sol: dict(peaks))
    monkeypatch.setattr(ipopt, "solve_on_mesh", lambda problem, guess=None, print_level=None: fake(100.0, nodes))
    monkeypatch.setattr(ipopt, "Solver", lambda ocp, **kw: SimpleNamespace(solve=lambda problem, start=None:
                                                                            fake(99.9, finer)))
    monkeypatch.setattr(ocp_mod, "build_ocp", lambda problem: SimpleNamespace(model=SimpleNamespace(is_3d=False)))
    monkeypatch.setattr(simulate, "interval_check", lambda sol: None)
    monkeypatch.setattr(refinement_rules, "interval_indicator", lambda sol: np.ones(len(sol.ocp.nodes) - 1))
    monkeypatch.setattr(refinement, "carry_over", lambda sol, ocp: SimpleNamespace(w=None))
    monkeypatch.setattr(refinement, "guess_objective_scaling", lambda ocp, problem, w: None)
    everywhere = np.sort(np.r_[nodes, 0.5 * (nodes[:-1] + nodes[1:])])  # 20 intervals asked for
    monkeypatch.setattr(refinement_rules, "split_nodes", lambda *a, **k: (everywhere, 0))
    monkeypatch.setattr(refinement, "cap_refinement", lambda old, new, ind, cap: (finer, 10 - n_split))
    base = load_problem(PROBLEMS / "set1_trunk.yaml")
    conv = replace(base.mesh.convergence, max_intervals=10 + n_split, min_refined_fraction=0.25,
                   refine_by="excitations")
    problem = replace(base, mesh=replace(base.mesh, convergence=conv))
    monkeypatch.setattr(type(problem), "with_nodes", lambda self, n: self)
    lines = []
    rec = refinement.solve_converged(problem, log=lines.append).mesh_convergence
    assert [h["intervals"] for h in rec["history"]] == [10, 10 + n_split]
    assert rec["history"][-1]["capped_intervals"] == 10 - n_split
    assert any("asked for 20 intervals" in str(line) for line in lines)
    assert rec["converged"] is converged
    assert converged or "max_intervals" in rec["reason"] and "min_refined_fraction" in rec["reason"]

    # the first mesh already at the cap: nothing can be split, the loop ends with the reason
    monkeypatch.setattr(refinement, "cap_refinement", lambda old, new, ind, cap: (old, 10))
    at_cap = replace(problem, mesh=replace(problem.mesh, convergence=replace(conv, max_intervals=10)))
    rec = refinement.solve_converged(at_cap, log=lambda *_: None).mesh_convergence
    assert not rec["converged"] and len(rec["history"]) == 1 and "max_intervals (10)" in rec["reason"]


@pytest.mark.parametrize("resolved", [True, False])
def test_an_interval_already_at_min_interval_counts_as_resolved_unless_told_otherwise(monkeypatch, resolved):
    """Two agreeing meshes whose last refinement could not split one interval the indicator pointed at (it is
    already min_interval_s long): converged, the interval counted (``resolved_at_min_interval``, default), or
    not converged with the reason (false)."""
    from types import SimpleNamespace

    from colloc_balance.solver import ipopt, refinement
    from colloc_balance.transcription import ocp as ocp_mod, outcomes
    from colloc_balance.verify import simulate

    nodes = np.linspace(0.0, 1.5, 11)
    peaks = {k: 1.0 for k in refinement.PEAK_KEYS}

    def fake(objective):
        return SimpleNamespace(ocp=SimpleNamespace(nodes=nodes), objective=objective, iterations=5,
                               status="Solve_Succeeded", success=True, wall_time_s=1.0)
    monkeypatch.setattr(outcomes, "peaks", lambda sol: dict(peaks))
    monkeypatch.setattr(ipopt, "solve_on_mesh", lambda problem, guess=None, print_level=None: fake(100.0))
    monkeypatch.setattr(ipopt, "Solver", lambda ocp, **kw: SimpleNamespace(solve=lambda problem, start=None: fake(99.9)))
    monkeypatch.setattr(ocp_mod, "build_ocp", lambda problem: SimpleNamespace(model=SimpleNamespace(is_3d=False)))
    monkeypatch.setattr(simulate, "interval_check", lambda sol: None)
    monkeypatch.setattr(refinement_rules, "interval_indicator", lambda sol: np.ones(10))
    monkeypatch.setattr(refinement, "carry_over", lambda sol, ocp: SimpleNamespace(w=None))
    monkeypatch.setattr(refinement, "guess_objective_scaling", lambda ocp, problem, w: None)
    more = np.sort(np.r_[nodes, 0.05])  # one interval split, one blocked
    monkeypatch.setattr(refinement_rules, "split_nodes", lambda *a, **k: (more, 1))
    base = load_problem(PROBLEMS / "set1_trunk.yaml")
    conv = replace(base.mesh.convergence, resolved_at_min_interval=resolved, refine_by="excitations")
    problem = replace(base, mesh=replace(base.mesh, convergence=conv))
    monkeypatch.setattr(type(problem), "with_nodes", lambda self, n: self)
    sol = refinement.solve_converged(problem, log=lambda *_: None)
    rec = sol.mesh_convergence
    assert rec["converged"] is resolved and rec["intervals_at_min_interval"] == 1
    if resolved:
        assert rec["reason"] == ""
    else:
        assert "min_interval_s" in rec["reason"]
    assert rec["history"][-1]["blocked_intervals"] == 1


def test_a_carried_start_may_take_one_and_a_half_times_the_last_cold_solve_per_halving():
    """The budget of a carried start: 1.5x the iterations of the last solve from the default guess per halving of
    the intervals since that mesh, at least one (rounded up), without those of the mesh's other starts, counting a
    sweep's first-mesh solve from the default guess that lost; none when no mesh was solved from the default guess."""
    assert refinement.CARRIED_BUDGET_FACTOR == 1.5
    history = [{"start": "default guess", "intervals": 50, "iterations": 80},
               {"start": "previous mesh", "intervals": 100, "iterations": 40}]
    assert refinement.carried_budget(history[:1], 100) == 120
    assert refinement.carried_budget(history, 200) == 180  # two halvings since the cold 50-interval mesh
    assert refinement.carried_budget(history, 400) == 270
    assert refinement.carried_budget(history, 75) == 120  # a capped refinement: one halving at least
    assert refinement.carried_budget(history) == 120  # the new mesh's size unknown: one halving
    failed = {"start": "default guess", "intervals": 200, "iterations": 150,
              "failed_start": {"start": "previous mesh", "iterations": 80}}
    assert refinement.carried_budget(history + [failed], 400) == 105
    rose = {"start": "previous mesh", "intervals": 200, "iterations": 130,
            "other_start": {"start": "default guess", "iterations": 91}}
    assert refinement.carried_budget(history + [rose], 400) == 137
    assert refinement.carried_budget([{"start": "warm from set2_cond1", "intervals": 50, "iterations": 30}]) is None
    won = {"start": "warm from set2_cond1", "intervals": 50, "iterations": 30, "default_guess_iterations": 71}
    assert refinement.carried_budget([won], 100) == 107  # the default guess lost the sweep's first mesh


def test_a_sweep_passes_the_losing_default_guess_solve_to_the_budget():
    """The first mesh's solve from the default guess counts for the carried budget when the neighbour's start won;
    not when it won itself (the record says so), failed, or was not tried."""
    from colloc_balance.studies.sweep import losing_default_guess_iterations

    warm = {"start": "warm from set2_cond1", "success": True, "iterations": 30, "chosen": True}
    cold = {"start": "default guess", "success": True, "iterations": 71, "chosen": False}
    assert losing_default_guess_iterations([warm, cold]) == 71
    assert losing_default_guess_iterations([dict(warm, chosen=False), dict(cold, chosen=True)]) is None
    assert losing_default_guess_iterations([warm, dict(cold, success=False)]) is None
    assert losing_default_guess_iterations([warm]) is None


def test_the_rule_follows_the_control_model_unless_given():
    """auto: the excitation indicator for free excitations, uniform halving for the spline (its variables do not
    depend on the mesh), the carried optimum for both on every model; refine_by and refined_start
    override them (their validation: ``test_convergence_keys_are_validated``)."""
    spline = load_problem(PROBLEMS / "set2_cond4.yaml")
    assert spline.excitation.parameterisation == "spline" and refinement.refinement_rule(spline) == "uniform"
    free = load_problem(PROBLEMS / "set2_cond4.yaml", {"excitation.parameterisation": "mesh"})
    assert refinement.refinement_rule(free) == "excitations"
    states = load_problem(PROBLEMS / "set2_cond4.yaml", {"mesh.convergence.refine_by": "states"})
    assert refinement.refinement_rule(states) == "states"
    assert refinement.refined_start(spline) == "previous"
    assert refinement.refined_start(free) == "previous"
    spline_3d = load_problem(PROBLEMS / "3d" / "set2_cond4.yaml")
    assert spline_3d.excitation.parameterisation == "spline" and refinement.refined_start(spline_3d) == "previous"
    primal = load_problem(PROBLEMS / "set2_cond4.yaml", {"mesh.convergence.refined_start": "primal"})
    assert refinement.refined_start(primal) == "primal"


def test_uniform_rule_halves_every_interval_above_twice_the_shortest():
    from types import SimpleNamespace

    nodes = np.array([0.0, 0.1, 0.1003, 0.5, 1.5])
    conv = Convergence(enabled=True, min_interval_s=1e-4, refine_by="uniform")
    sol = SimpleNamespace(ocp=SimpleNamespace(nodes=nodes))
    _, new, blocked = refinement.next_mesh(sol, conv, "uniform")
    np.testing.assert_allclose(new, [0.0, 0.05, 0.1, 0.10015, 0.1003, 0.30015, 0.5, 1.0, 1.5])
    assert blocked == 0
    conv = replace(conv, min_interval_s=2e-4)  # the 0.3 ms interval can no longer be halved
    _, new, blocked = refinement.next_mesh(sol, conv, "uniform")
    assert len(new) == 8 and blocked == 1


def test_carried_spline_start_keeps_its_rows_and_the_start_multipliers_in_place(small):
    """Onto a mesh twice as fine: the joint accelerations and tendon-force rates at every new point come from
    the explicit dynamics, so the inverse-dynamics and contraction rows hold there (to rounding: the same
    equations); the initial state's bound multipliers (not a density: the state is fixed there) stay on the
    first point instead of leaking into the new point beside it."""
    import casadi as ca

    from colloc_balance.transcription.ocp import build_ocp

    p, sol = small
    assert p.excitation.parameterisation == "spline"
    nodes = sol.ocp.nodes
    new = build_ocp(p.with_nodes(np.sort(np.r_[nodes, 0.5 * (nodes[:-1] + nodes[1:])])))
    g = carry_over(sol, new)
    residuals = np.array(ca.Function("eq", [new.nlp["x"], new.nlp["p"]], [new.outputs(new.nlp["x"], new.nlp["p"])[6]])(
        g.w, new.parameters()))
    assert np.max(np.abs(residuals)) < 1e-6
    n_x = new.layout.n_x
    lx = g.lam_x[:n_x * len(new.times)].reshape(-1, n_x)
    old = sol.lam_x[:n_x * len(sol.times)].reshape(-1, n_x)
    np.testing.assert_array_equal(lx[0], old[0])
    # on points half as far apart, a density's multipliers are at most those of the old interior points
    assert np.max(np.abs(lx[1])) <= np.max(np.abs(old[1:-1]))


@pytest.mark.parametrize("parameterisation, retried", [("spline", False), ("mesh", True)])
def test_a_rise_is_solved_cold_too_only_under_free_excitations(monkeypatch, parameterisation, retried):
    """retry_on_rise: under free excitations refinement lowers the objective, so a carried start's optimum 10 %
    above the previous mesh's is solved from the default guess too; under the spline the objective rises with
    the mesh, and the carried start's optimum stands."""
    from types import SimpleNamespace

    from colloc_balance.solver import ipopt
    from colloc_balance.transcription import ocp as ocp_mod, outcomes

    old_nodes, new_nodes = np.linspace(0.0, 1.5, 11), np.linspace(0.0, 1.5, 21)
    solves = []

    def fake_solver(ocp, **kw):
        def solve(problem, start=None):
            solves.append("carried" if start is not None else "default guess")
            return SimpleNamespace(ocp=SimpleNamespace(nodes=new_nodes), objective=110.0, iterations=7,
                                   status="Solve_Succeeded", success=True)
        return SimpleNamespace(solve=solve)
    monkeypatch.setattr(ipopt, "Solver", fake_solver)
    monkeypatch.setattr(outcomes, "peaks", lambda sol: {"com_cm": 1.0})
    monkeypatch.setattr(ocp_mod, "build_ocp", lambda problem: SimpleNamespace(model=SimpleNamespace(is_3d=False)))
    monkeypatch.setattr(refinement, "carry_over", lambda sol, ocp: SimpleNamespace(w=None))
    monkeypatch.setattr(refinement, "guess_objective_scaling", lambda ocp, problem, w: None)
    problem = load_problem(PROBLEMS / "set1_trunk.yaml", {"excitation.parameterisation": parameterisation})
    monkeypatch.setattr(type(problem), "with_nodes", lambda self, n: self)
    assert problem.mesh.convergence.retry_on_rise
    previous = SimpleNamespace(ocp=SimpleNamespace(nodes=old_nodes), objective=100.0)
    _, record = refinement._solve_refined(problem, previous, new_nodes, 0, lambda *a: None)
    assert solves == (["carried", "default guess"] if retried else ["carried"])
    assert ("other_start" in record) is retried
