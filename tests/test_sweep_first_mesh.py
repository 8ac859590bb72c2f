"""Sweep with mesh convergence: a warm-started case's starts are solved on its own first mesh (``first_mesh: own``,
the default) or on the coarser of the two meshes its neighbour's loop ended on (``neighbour``); a neighbour that
does not record its meshes, or whose mesh does not fit, leaves the case on its own mesh."""
from __future__ import annotations

import json
from dataclasses import replace
from pathlib import Path

import numpy as np
import pytest

from colloc_balance.problem.problem_file import load_problem
from colloc_balance.problem.sections import Convergence
from colloc_balance.solver.refinement import own_nodes
from colloc_balance.studies import starts, sweep

PROBLEMS = Path(__file__).resolve().parent.parent / "problems"


def _small(name: str, intervals: int = 10, rounds: int = 2):
    """A study case on 10 intervals with at most ``rounds`` refinements and tolerances no two meshes meet, so every
    loop solves ``rounds`` + 1 meshes: the mesh each one starts on is under test, not the answers. Refined meshes
    start from the default guess: on meshes this coarse the carried optimum is a poor start (on 16 intervals,
    set1_trunk's 8-interval optimum ran out of its budget of 61 iterations, then took 47 from the default guess;
    set2_cond1's took 163 against 66), and how a refined mesh starts has its own tests (test_checkpoint.py,
    test_refinement.py)."""
    p = load_problem(PROBLEMS / f"{name}.yaml").with_intervals(intervals)
    conv = Convergence(enabled=True, objective_rel_tol=1e-9, peak_deg_tol=1e-9, peak_cm_tol=1e-9, max_rounds=rounds,
                       refined_start="default")
    return replace(p, mesh=replace(p.mesh, convergence=conv))


def _history(out: Path, case: str) -> list[dict]:
    return json.loads((out / case / "summary.json").read_text())["mesh"]["history"]


def _write_without_checks(out, problem, sol, attempts) -> dict:
    """What a warm start reads of a finished case (the summary's mesh history, the primal-dual solution), without
    the forward checks and figures of the real case folder (tested elsewhere), which would cost most of this test."""
    folder = Path(out) / problem.case
    folder.mkdir(parents=True)
    np.savez(folder / "solution.npz", w=sol.w, lam_g=sol.lam_g, lam_x=sol.lam_x, nodes_s=sol.ocp.nodes)
    summ = {"mesh": {"history": sol.mesh_convergence["history"]}, "attempts": attempts}
    (folder / "summary.json").write_text(json.dumps(summ))
    return summ


@pytest.mark.slow(seconds=20)
def test_a_warm_started_case_starts_on_its_neighbours_last_but_one_mesh(tmp_path, monkeypatch):
    monkeypatch.setattr(sweep, "write_checked_case", _write_without_checks)
    # the neighbour's loop: 8 intervals, then one refinement; the case's own first mesh would be 10 intervals
    first, second = _small("set1_trunk", intervals=8, rounds=1), _small("set2_cond1", rounds=1)
    sweep._solve_case(first, str(tmp_path), None)
    neighbour = _history(tmp_path, "set1_trunk")
    assert len(neighbour) == 2 and all("nodes_s" in rec for rec in neighbour)  # every mesh recorded, nodes and all
    assert neighbour[0]["nodes_s"] == pytest.approx(list(own_nodes(first)), abs=1e-12)

    summ = sweep._solve_case(second, str(tmp_path / "nb"), str(tmp_path / "set1_trunk"), first_mesh="neighbour")
    start_nodes = summ["mesh"]["history"][0]["nodes_s"]
    assert start_nodes == pytest.approx(neighbour[-2]["nodes_s"], abs=1e-12)
    assert [a["intervals"] for a in summ["attempts"]] == [neighbour[-2]["intervals"]] * 2  # both starts on it
    assert {a["start"] for a in summ["attempts"]} == {"warm from set1_trunk", "default guess"}
    assert summ["mesh"]["history"][0]["start"].endswith(
        f", on the {neighbour[-2]['intervals']}-interval mesh of set1_trunk")
    assert summ["mesh"]["history"][1]["intervals"] > neighbour[-2]["intervals"]  # and the loop goes on from there
    cold = next(a for a in summ["attempts"] if a["start"] == "default guess")
    # the budget's measure: the default guess's iterations on that mesh, kept when it lost the mesh
    assert summ["mesh"]["history"][0].get("default_guess_iterations") == (None if cold["chosen"] else cold["iterations"])


class _Stop(Exception):
    pass


@pytest.mark.parametrize("first_mesh, fits", [("neighbour", True), ("own", True), ("neighbour", False)])
def test_the_sweep_solves_the_starts_on_the_mesh_it_was_told(tmp_path, monkeypatch, first_mesh, fits):
    problem = _small("set2_cond1")
    good = list(own_nodes(problem))
    nodes = good[:1] + [good[1] / 2] + good[1:] if fits else list(np.linspace(0.0, 1.5, 11))
    folder = _folder_with_history(tmp_path, [{"intervals": len(nodes) - 1, "nodes_s": nodes}] * 2)
    seen = []

    def record_the_mesh(p, guess_dir, starts, multistart, print_level=0):
        seen.append(list(own_nodes(p)))
        raise _Stop
    monkeypatch.setattr(sweep, "best_first_mesh", record_the_mesh)
    with pytest.raises(_Stop):
        sweep._solve_case(problem, str(tmp_path / "out"), str(folder), first_mesh=first_mesh)
    expected = nodes if first_mesh == "neighbour" and fits else good
    assert seen[0] == pytest.approx(expected, abs=1e-12)


def _folder_with_summary(tmp_path: Path, summary: dict, name: str = "neighbour") -> Path:
    folder = tmp_path / name
    folder.mkdir()
    (folder / "summary.json").write_text(json.dumps(summary))
    return folder


def _folder_with_history(tmp_path: Path, history, name: str = "neighbour") -> Path:
    return _folder_with_summary(tmp_path, {"mesh": {"history": history}}, name)


def test_the_start_mesh_is_the_last_but_one_of_the_neighbours_loop_or_its_only_one(tmp_path):
    nodes = [[0.0, 0.1, 1.485, 1.5], [0.0, 0.05, 0.1, 1.485, 1.5], [0.0, 0.05, 0.1, 0.2, 1.485, 1.5]]
    loop = _folder_with_history(tmp_path, [{"intervals": len(n) - 1, "nodes_s": n} for n in nodes])
    assert starts.neighbour_start_nodes(loop) == pytest.approx(nodes[1])
    (loop / "summary.json").write_text(json.dumps({"mesh": {"history": [{"intervals": 3, "nodes_s": nodes[0]}]}}))
    assert starts.neighbour_start_nodes(loop) == pytest.approx(nodes[0])


@pytest.mark.parametrize("summary", [{"mesh": {"intervals": 50}},  # the loop was off: no history
                                     {"mesh": {"history": [{"intervals": 3}, {"intervals": 5}]}}])  # older folder
def test_a_neighbour_without_recorded_meshes_leaves_the_case_on_its_own_mesh(tmp_path, summary):
    folder = _folder_with_summary(tmp_path, summary)
    assert starts.neighbour_start_nodes(folder) is None
    problem = _small("set2_cond1")
    assert starts.starting_mesh_problem(problem, str(folder)) is problem


def test_the_default_first_mesh_is_the_cases_own():
    import inspect

    assert starts.FIRST_MESHES[0] == "own"
    for f in (sweep.run_sweep, sweep._solve_case):
        assert inspect.signature(f).parameters["first_mesh"].default == "own"


def test_an_unknown_first_mesh_is_refused(tmp_path):
    with pytest.raises(ValueError, match="first_mesh 'coarse'"):
        sweep.run_sweep(PROBLEMS / "table2.yaml", tmp_path, first_mesh="coarse")
