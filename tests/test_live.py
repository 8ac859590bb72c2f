"""A sweep worker's live report (``solver/live.py``): the running solve's Ipopt iteration, objective and largest
constraint violation written to ``OUT/.live/<case>.json`` while it runs, read by the sweep's progress line, removed
when the solve ends, and without any effect on the solve."""
from __future__ import annotations

import json
from pathlib import Path

import numpy as np

from colloc_balance.problem.problem_file import load_problem
from colloc_balance.solver import live
from colloc_balance.solver.checkpoint import checkpoint_folder
from colloc_balance.solver.ipopt import Solver
from colloc_balance.studies.sweep import running_detail
from colloc_balance.transcription.ocp import build_ocp

PROBLEMS = Path(__file__).resolve().parent.parent / "problems"


def test_a_reporting_solve_writes_its_iterations_and_ends_where_a_silent_one_does(tmp_path, monkeypatch):
    problem = load_problem(PROBLEMS / "set1_trunk.yaml", {"mesh.convergence.enabled": False, "mesh.intervals": 8})
    silent = Solver(build_ocp(problem), print_level=0).solve(problem)
    seen = []
    writes = live.IterationReport._write

    def spy(self, arg):  # what a reader of the file sees at each write
        writes(self, arg)
        seen.append(json.loads(self.path.read_text()))

    monkeypatch.setattr(live.IterationReport, "_write", spy)
    monkeypatch.setattr(live, "MIN_INTERVAL_S", 0.0)  # every iteration written
    path = live.live_file(tmp_path, "set1_trunk")
    with live.reporting_to(path):
        reported = Solver(build_ocp(problem), print_level=0).solve(problem)
    assert not path.exists()  # removed when the solve returns
    assert silent.success and reported.iterations == silent.iterations
    np.testing.assert_array_equal(reported.w, silent.w)  # the callback reads the iterate, bit for bit the same path
    # iterations 0..N, each with the NLP's size; Ipopt's start is infeasible, its optimum feasible to 1e-6
    assert [s["iteration"] for s in seen] == list(range(silent.iterations + 1))
    assert {s["intervals"] for s in seen} == {8}
    assert seen[0]["infeasibility"] > 1e-3 and seen[-1]["infeasibility"] < 1e-6
    assert abs(seen[-1]["objective"] - silent.objective) <= 1e-9 * abs(silent.objective)


def test_no_report_outside_a_reporting_block():
    assert live.iteration_callback(8, 10, np.zeros(3), np.zeros(3)) is None


def test_cases_run_as_threads_report_each_to_its_own_file(tmp_path):
    """A Dask worker may run two cases as threads of one process: blocks that overlap and end in either order."""
    import threading

    both_in, a_out = threading.Barrier(2), threading.Event()
    seen = {}

    def case(name):
        with live.reporting_to(tmp_path / f"{name}.json"):
            both_in.wait(5)
            if name == "b":
                a_out.wait(5)  # a's block has ended: b still reports to its own file
            seen[name] = live.iteration_callback(8, 3, np.zeros(2), np.zeros(2)).path.name
        if name == "a":
            a_out.set()

    threads = [threading.Thread(target=case, args=(n,)) for n in "ab"]
    for t in threads:
        t.start()
    for t in threads:
        t.join(10)
    assert seen == {"a": "a.json", "b": "b.json"}
    assert live.iteration_callback(8, 3, np.zeros(2), np.zeros(2)) is None


def test_the_progress_line_shows_the_running_solve(tmp_path):
    state = checkpoint_folder(tmp_path, "b") / "state.json"
    state.parent.mkdir(parents=True)
    state.write_text(json.dumps({"history": [{"intervals": 50}, {"intervals": 100}]}))
    report = live.live_file(tmp_path, "b")
    report.parent.mkdir(parents=True)
    report.write_text(json.dumps({"intervals": 200, "iteration": 87, "objective": 71822.14, "infeasibility": 3.1e-7}))
    assert running_detail(tmp_path, ["a", "b"]) == ("a: first mesh; b: mesh 2 (100 intervals) solved, now 200 "
                                                    "intervals: iteration 87, objective 71,822.1, infeasibility 3.1e-07")
    report.write_text("{")  # half a file (not written atomically by someone else): no detail rather than an error
    assert running_detail(tmp_path, ["b"]) == "b: mesh 2 (100 intervals) solved"
