"""Mesh-loop checkpoints: an interrupted convergence loop resumes at the last mesh it solved and ends exactly where
the uninterrupted loop ends; a checkpoint of another configuration is discarded; a sweep case resumes without
solving its starts again."""
from __future__ import annotations

import json
from dataclasses import replace
from pathlib import Path
from types import SimpleNamespace

import numpy as np
import pytest

from colloc_balance.problem.problem_file import load_problem
from colloc_balance.problem.sections import Convergence
from colloc_balance.solver.checkpoint import Checkpoint, checkpoint_folder
from colloc_balance.solver import refinement
from colloc_balance.solver.refinement import solve_converged
from colloc_balance.solver.refinement_rules import refined_start

PROBLEMS = Path(__file__).resolve().parent.parent / "problems"


@pytest.fixture(scope="module")
def small():
    """set1_trunk on 6 intervals with tolerances no two meshes meet and two refinements at most (6 -> 12 -> 24
    intervals, every interval halved, ~10 s a loop): small enough to run the loop several times in CI. The
    answers are coarse; what is tested is that an interrupted loop ends exactly where the whole one ends."""
    p = load_problem(PROBLEMS / "set1_trunk.yaml").with_intervals(6)
    conv = Convergence(enabled=True, objective_rel_tol=1e-9, peak_deg_tol=1e-9, peak_cm_tol=1e-9, max_rounds=2)
    return replace(p, mesh=replace(p.mesh, convergence=conv))


@pytest.fixture(scope="module")
def whole(small):
    """The loop of ``small`` run through, uninterrupted."""
    return solve_converged(small, print_level=0, log=lambda *a: None)


class _Interrupt(Exception):
    pass


def _interrupt_at(n: int):
    """A log that raises on its ``n``-th line (line 1 is the first mesh's, line k + 1 round k's): the process
    stopping right after that mesh was solved, before the loop saved it."""
    lines = []

    def log(line):
        lines.append(line)
        if len(lines) == n:
            raise _Interrupt
    return log


def _one_round(small, intervals: int | None = None):
    """``small`` with one refinement (max_rounds 1), on ``intervals`` first (None: its own 6). From 12 the refined
    mesh is solved from the carried start in one solve; from 6 the carried start runs out of its budget."""
    p = replace(small, mesh=replace(small.mesh, convergence=replace(small.mesh.convergence, max_rounds=1)))
    return p if intervals is None else p.with_intervals(intervals)


def _resumed_without_vectors(problem, folder: Path, key: str) -> tuple:
    """(solution, log lines) of ``problem``'s loop resumed from the checkpoint in ``folder`` after its vectors files
    were deleted (its state copied to another machine alone)."""
    for f in folder.glob("*.npz"):
        f.unlink()
    lines = []
    sol = solve_converged(problem, print_level=0, log=lines.append,
                          checkpoint=Checkpoint(folder, key, vectors_optional=True))
    return sol, lines


def _strip_times(history: list[dict]) -> list[dict]:
    """The records without their wall times, also those of a mesh's other starts (a retried or failed start)."""
    def strip(rec: dict) -> dict:
        return {k: (strip(v) if isinstance(v, dict) and k in ("other_start", "failed_start") else v)
                for k, v in rec.items() if k != "wall_time_s"}
    return [strip(rec) for rec in history]


@pytest.mark.slow(seconds=60)
def test_an_interrupted_mesh_loop_resumes_at_its_last_saved_mesh_and_ends_where_the_whole_loop_ends(small, whole,
                                                                                                    tmp_path):
    assert len(whole.mesh_convergence["history"]) == 3  # 2 refinements: the tolerances never agree
    # the 6-interval optimum is far from the 12-interval one: its carried start runs out of its budget (1.5x the
    # first mesh's iterations) and the mesh is solved from the default guess
    first, refined = whole.mesh_convergence["history"][:2]
    assert refined["start"] == "default guess" and refined["failed_start"]["start"] == "previous mesh"
    assert refined["failed_start"]["status"] == "Maximum_Iterations_Exceeded"
    assert refined["failed_start"]["iterations"] == refinement.carried_budget([first], refined["intervals"])

    ck = Checkpoint(tmp_path / "ck", "key")
    with pytest.raises(_Interrupt):  # stopped in round 1 (its carried start given up), before it was saved
        solve_converged(small, print_level=0, log=_interrupt_at(2), checkpoint=ck)
    state = json.loads((tmp_path / "ck" / "state.json").read_text())
    assert len(state["history"]) == 1 and state["final"] is None

    lines = []
    resumed = solve_converged(small, print_level=0, log=lines.append, checkpoint=Checkpoint(tmp_path / "ck", "key"))
    assert "resuming the mesh loop" in lines[0]
    mc = resumed.mesh_convergence
    assert mc["resumed_after_mesh"] == 0
    # the same meshes, objectives, peaks and iterations as the loop that ran through, to the last bit
    assert _strip_times(mc["history"]) == _strip_times(whole.mesh_convergence["history"])
    assert resumed.objective == whole.objective and np.array_equal(resumed.w, whole.w)
    assert (mc["converged"], mc["reason"]) == (whole.mesh_convergence["converged"], whole.mesh_convergence["reason"])

    # a loop that had ended (only its result unwritten) is not solved again: its verdict and last mesh are read back
    again = solve_converged(small, print_level=0, log=lambda *a: None, checkpoint=Checkpoint(tmp_path / "ck", "key"))
    assert again.iterations == resumed.iterations and np.array_equal(again.w, resumed.w)
    assert _strip_times(again.mesh_convergence["history"]) == _strip_times(mc["history"])


@pytest.mark.slow(seconds=25)
def test_a_spline_loop_resumes_from_its_state_alone_when_its_vectors_were_not_copied(small, tmp_path):
    """A checkpoint's state.json copied to another machine without the vectors (as the reference tables keep their
    unfinished cases): every interval is halved, so the loop goes on from the recorded nodes, the next mesh from
    the default guess, and solves what a whole loop that starts every refined mesh there solves."""
    one_round = _one_round(small)
    assert refined_start(one_round) == "previous"
    # its own uninterrupted loop (6 -> 12 intervals, a few seconds), not the ``whole`` fixture: the fixture would be
    # solved a second time on whichever other test worker ran this test
    from_default = replace(one_round, mesh=replace(one_round.mesh, convergence=replace(
        one_round.mesh.convergence, refined_start="default")))
    whole = solve_converged(from_default, print_level=0, log=lambda *a: None)
    ck = Checkpoint(tmp_path / "ck", "key", vectors_optional=True)
    with pytest.raises(_Interrupt):  # stopped in round 1 (its carried start given up), before it was saved
        solve_converged(one_round, print_level=0, log=_interrupt_at(2), checkpoint=ck)
    resumed, lines = _resumed_without_vectors(one_round, tmp_path / "ck", "key")
    assert "resuming the mesh loop" in lines[0] and "vectors are not in the checkpoint" in lines[1]
    assert any("this mesh starts from the default guess" in line for line in lines)
    assert resumed.mesh_convergence["resumed_after_mesh"] == 0
    # the meshes of the uninterrupted loop, to the last bit of every objective and peak
    assert _strip_times(resumed.mesh_convergence["history"]) == _strip_times(whole.mesh_convergence["history"])
    assert resumed.objective == whole.objective and np.array_equal(resumed.w, whole.w)

    # a loop that had ended on a mesh whose vectors are gone: that mesh is solved again from the default guess (here
    # its own start), to the same optimum
    again, lines = _resumed_without_vectors(one_round, tmp_path / "ck", "key")
    assert any("solving it again from the default guess" in line for line in lines)
    assert np.array_equal(again.w, resumed.w) and again.objective == resumed.objective
    h_again, h_resumed = again.mesh_convergence["history"], resumed.mesh_convergence["history"]
    assert _strip_times(h_again[:-1]) == _strip_times(h_resumed[:-1])
    # the last mesh's record counts both solves of it, and says so
    assert h_again[-1]["solved_again"] and h_again[-1]["iterations"] == 2 * h_resumed[-1]["iterations"]
    assert h_again[-1]["objective"] == h_resumed[-1]["objective"] and h_again[-1]["peaks"] == h_resumed[-1]["peaks"]
    assert (again.mesh_convergence["converged"], again.mesh_convergence["reason"]) == \
        (resumed.mesh_convergence["converged"], resumed.mesh_convergence["reason"])


def test_a_state_without_vectors_is_kept_only_where_the_loop_can_go_on_without_them(tmp_path):
    record = {"intervals": 2, "nodes_s": [0.0, 0.75, 1.5], "objective": 1.0, "success": True, "status": "x",
              "start": "default guess"}
    Checkpoint(tmp_path / "ck", "one")._write_state({"history": [record], "last": "mesh_00.npz"})
    kept = Checkpoint(tmp_path / "ck", "one", vectors_optional=True)
    assert not kept.discarded and kept.has_mesh and not kept.vectors_kept
    np.testing.assert_array_equal(kept.history[-1]["nodes_s"], [0.0, 0.75, 1.5])
    assert Checkpoint(tmp_path / "ck", "one").discarded  # a loop that needs the vectors (free excitations)
    Checkpoint(tmp_path / "old", "one")._write_state({"history": [{"intervals": 50}], "last": "mesh_00.npz"})
    assert Checkpoint(tmp_path / "old", "one", vectors_optional=True).discarded  # its nodes were not recorded
    Checkpoint(tmp_path / "carried", "one")._write_state({"history": [{**record, "start": "previous mesh"}],
                                                           "last": "mesh_00.npz"})
    assert not Checkpoint(tmp_path / "carried", "one", vectors_optional=True).discarded  # solved again if need be
    for name, bad in [("scalar", {**record, "nodes_s": 1.5}), ("short", {**record, "intervals": 3})]:
        Checkpoint(tmp_path / name, "one")._write_state({"history": [bad], "last": "mesh_00.npz"})
        assert Checkpoint(tmp_path / name, "one", vectors_optional=True).discarded, name
    (tmp_path / "victim.npz").write_bytes(b"")
    Checkpoint(tmp_path / "far", "one")._write_state({"history": [record], "last": "../victim.npz"})
    assert Checkpoint(tmp_path / "far", "one", vectors_optional=True).discarded  # only mesh_NN.npz is its own file
    assert (tmp_path / "victim.npz").exists()
    ck = Checkpoint(tmp_path / "damaged", "one")
    ck._write_state({"history": [record], "last": "mesh_00.npz"})
    (tmp_path / "damaged" / "mesh_00.npz").write_bytes(b"PK\x03\x04 not a whole zip file")
    assert Checkpoint(tmp_path / "damaged", "one", vectors_optional=True).discarded  # damaged is not missing


def test_the_spline_loop_can_go_on_without_vectors_and_free_excitations_cannot():
    from colloc_balance.solver.refinement_rules import resumable_without_vectors

    p = load_problem(PROBLEMS / "set1_trunk.yaml")
    assert resumable_without_vectors(p)
    assert not resumable_without_vectors(load_problem(PROBLEMS / "set1_trunk.yaml",
                                                      {"excitation.parameterisation": "mesh"}))
    assert not resumable_without_vectors(load_problem(PROBLEMS / "set1_trunk.yaml",
                                                      {"mesh.convergence.refine_by": "states"}))
    assert resumable_without_vectors(load_problem(PROBLEMS / "set1_trunk.yaml",
                                                  {"mesh.convergence.refined_start": "previous"}))


def test_a_checkpoint_of_another_configuration_is_discarded_not_resumed(tmp_path):
    ck = Checkpoint(tmp_path / "ck", "one")
    ck.save_attempts([{"start": "default guess"}])
    assert Checkpoint(tmp_path / "ck", "one").attempts == [{"start": "default guess"}]
    other = Checkpoint(tmp_path / "ck", "two")
    assert other.discarded and other.attempts is None and not other.has_mesh
    assert not (tmp_path / "ck").exists()
    ck = Checkpoint(tmp_path / "gone", "one")  # a state whose vectors were deleted by hand: nothing to resume
    ck._write_state({"history": [{"intervals": 50}], "last": "mesh_00.npz"})
    assert not Checkpoint(tmp_path / "gone", "one").has_mesh
    ck = Checkpoint(tmp_path / "damaged", "one")  # vectors that cannot be read (a disk fault): discarded
    ck._write_state({"history": [{"intervals": 50}], "last": "mesh_00.npz"})
    (tmp_path / "damaged" / "mesh_00.npz").write_bytes(b"PK\x03\x04 not a whole zip file")
    damaged = Checkpoint(tmp_path / "damaged", "one")
    assert damaged.discarded and not damaged.has_mesh
    (tmp_path / "bad").mkdir()
    (tmp_path / "bad" / "state.json").write_text("{not json")  # a half-written state cannot be: it is not resumed
    assert not Checkpoint(tmp_path / "bad", "one").has_mesh


def test_a_checkpoint_saved_under_an_earlier_key_of_the_same_problem_is_resumed_and_saved_under_the_new_one(tmp_path):
    old = Checkpoint(tmp_path / "ck", "v1hash start=default guess")
    old.save_attempts([{"start": "default guess"}])
    new = Checkpoint(tmp_path / "ck", "v2hash start=default guess", ("v1hash start=default guess",))
    assert not new.discarded and new.attempts == [{"start": "default guess"}]
    new.save_attempts([{"start": "default guess"}, {"start": "again"}])
    assert Checkpoint(tmp_path / "ck", "v2hash start=default guess").attempts[-1] == {"start": "again"}
    assert Checkpoint(tmp_path / "ck", "v3hash start=default guess", ("v1hash start=default guess",)).discarded


@pytest.mark.slow(seconds=40)
def test_a_sweep_case_resumes_its_mesh_loop_without_solving_its_starts_again(small, tmp_path, monkeypatch):
    from colloc_balance.solver import ipopt, refinement
    from colloc_balance.studies import sweep

    # from 12 intervals, where the refined mesh is solved from the carried start in one solve
    problem = _one_round(small, 12)
    real_record = refinement.mesh_record
    calls = []

    def stop_after_the_first_refinement(*a, **k):
        calls.append(1)
        if len(calls) == 2:  # round 1's record: the process stops before the case is written
            raise _Interrupt
        return real_record(*a, **k)
    monkeypatch.setattr(refinement, "mesh_record", stop_after_the_first_refinement)
    with pytest.raises(_Interrupt):
        sweep._solve_case(problem, str(tmp_path), None)
    state = json.loads((checkpoint_folder(tmp_path, problem.case) / "state.json").read_text())
    assert [a["start"] for a in state["attempts"]] == ["default guess"] and len(state["history"]) == 1
    monkeypatch.setattr(refinement, "mesh_record", real_record)

    # resumed: the first mesh is not solved again (no start solves), only the refinement; the attempts are kept
    starts = []
    real_solver = ipopt.Solver

    class CountingSolver(real_solver):
        def __init__(self, ocp, warm=False, print_level=None, mu_init=None, **options):
            starts.append(mu_init)
            super().__init__(ocp, warm=warm, print_level=print_level, mu_init=mu_init, **options)
    monkeypatch.setattr(ipopt, "Solver", CountingSolver)
    summ = sweep._solve_case(problem, str(tmp_path), None)
    # one solve: the refined mesh, from where the loop starts it (the first mesh's vectors were kept)
    assert refinement.refined_start(problem) == "previous"
    assert starts == [problem.mesh.convergence.warm_mu_init]
    assert [a["start"] for a in summ["attempts"]] == ["default guess"]
    assert summ["mesh"]["convergence"]["resumed_after_mesh"] == 0
    from colloc_balance.output.terminal import format_summary  # the terminal summary and the page say so

    assert "resumed after mesh 1, times summed over both runs" in format_summary(summ)
    assert "Resumed from its checkpoint after mesh 1" in (tmp_path / problem.case / "index.html").read_text()
    assert len(summ["mesh"]["history"]) == 2
    assert not checkpoint_folder(tmp_path, problem.case).exists()  # removed once the case folder is written


def test_the_sweep_progress_line_says_where_running_mesh_loops_are_and_times_only_this_run(tmp_path):
    import time

    from colloc_balance.studies.sweep import _progress, running_detail

    Checkpoint(checkpoint_folder(tmp_path, "a"), "k").save_attempts([])  # starts tried, no mesh saved yet
    state = checkpoint_folder(tmp_path, "b") / "state.json"
    state.parent.mkdir(parents=True)
    state.write_text(json.dumps({"history": [{"intervals": 50}, {"intervals": 76}]}))
    assert running_detail(tmp_path, ["a", "b", "c"]) == \
        "a: first mesh; b: mesh 2 (76 intervals) solved; c: first mesh"
    lines = []
    # 10 of 23 were finished by an earlier run, 1 in this one after 100 s: 12 left at 100 s each
    _progress(11, 1, 0, 23, time.perf_counter() - 100.0, lines.append, done_before=10, detail="b: mesh 2")
    assert "ETA 1200 s" in lines[0] and lines[0].endswith("b: mesh 2")
    _progress(10, 1, 0, 23, time.perf_counter(), lines.append, done_before=10)
    assert "ETA ?" in lines[1]


@pytest.mark.slow(seconds=15)
def test_a_loop_that_ends_on_agreement_saves_the_mesh_it_ends_on(small, tmp_path):
    """A process killed after the loop's verdict but before the case was written resumes with the final mesh, not the
    one before it."""
    # tolerances any two meshes meet (6 and 12 intervals differ ~10x in objective and by 25 deg in a peak)
    loose = Convergence(enabled=True, objective_rel_tol=1e3, peak_deg_tol=1e3, peak_cm_tol=1e3, max_rounds=2)
    agreeing = replace(small, mesh=replace(small.mesh, convergence=loose))
    done = solve_converged(agreeing, print_level=0, log=lambda *a: None, checkpoint=Checkpoint(tmp_path / "ck", "k"))
    assert done.mesh_convergence["converged"] and len(done.mesh_convergence["history"]) == 2
    state = json.loads((tmp_path / "ck" / "state.json").read_text())
    assert state["last"] == "mesh_01.npz" and state["final"]["converged"]
    again = solve_converged(agreeing, print_level=0, log=lambda *a: None, checkpoint=Checkpoint(tmp_path / "ck", "k"))
    assert np.array_equal(again.w, done.w) and len(again.ocp.nodes) == len(done.ocp.nodes)


@pytest.mark.slow(seconds=20)
def test_a_carried_mesh_the_loop_ended_on_whose_vectors_are_gone_is_solved_again_and_says_if_it_differs(small,
                                                                                                        tmp_path):
    """A loop that ended on a mesh solved from the carried start, its state copied without the vectors: that mesh is
    solved again from the default guess and checked against its record. Here the two starts end in optima 6e-5
    apart (24 intervals), beyond this loop's 1e-9 tolerance: the new solve's figures replace the record's, and the
    loop does not count as converged, saying why."""
    one_round = _one_round(small, 12)
    done = solve_converged(one_round, print_level=0, log=lambda *a: None,
                           checkpoint=Checkpoint(tmp_path / "ck", "k", vectors_optional=True))
    last = done.mesh_convergence["history"][-1]
    assert last["start"] == "previous mesh" and "failed_start" not in last
    again, lines = _resumed_without_vectors(one_round, tmp_path / "ck", "k")
    assert any("solving it again from the default guess" in line for line in lines)
    rec = again.mesh_convergence["history"][-1]
    assert rec["solved_again"] and rec["objective"] == again.objective != last["objective"]
    assert not again.mesh_convergence["converged"] and "did not reproduce its record" in again.mesh_convergence["reason"]


@pytest.mark.slow(seconds=50)
def test_a_mesh_interrupted_in_the_cold_solve_after_its_carried_start_was_given_up_resumes_that_solve(small, tmp_path,
                                                                                                     monkeypatch):
    """6 -> 12 intervals: the carried start runs out of its budget and the mesh is solved from the default guess.
    A process killed inside that solve leaves its iterate; the resumed loop goes on with that solve, not with the
    carried start again, and reaches the uninterrupted optimum."""
    from colloc_balance.solver import checkpoint as checkpoint_mod

    one_round = _one_round(small)
    whole = solve_converged(one_round, print_level=0, log=lambda *a: None)
    full = whole.mesh_convergence["history"][-1]
    cold_iterations = full["iterations"] - full["failed_start"]["iterations"]
    stop_at = cold_iterations // 2

    monkeypatch.setattr(checkpoint_mod, "ITERATE_EVERY_S", 0.0)
    real_save = Checkpoint.save_iterate

    def keep_until(self, nodes_s, start, iterate, after=None):  # the cold solve "dies" after its stop_at is kept
        if start != "default guess" or iterate["iteration"] <= stop_at:
            real_save(self, nodes_s, start, iterate, after)
    monkeypatch.setattr(Checkpoint, "save_iterate", keep_until)
    with pytest.raises(_Interrupt):  # line 3: round 1's record, after both of its solves
        solve_converged(one_round, print_level=0, log=_interrupt_at(3), checkpoint=Checkpoint(tmp_path / "ck", "k"))
    monkeypatch.setattr(Checkpoint, "save_iterate", real_save)

    lines = []
    resumed = solve_converged(one_round, print_level=0, log=lines.append, checkpoint=Checkpoint(tmp_path / "ck", "k"))
    assert any("carried start was given up before the process stopped" in line for line in lines)
    assert any(f"resuming this mesh's solve at iteration {stop_at}" in line for line in lines)
    rec = resumed.mesh_convergence["history"][-1]
    assert rec["start"] == "default guess" and rec["given_up_start"] == "previous mesh"
    assert rec["resumed_at_iteration"] == stop_at
    assert rec["objective"] == pytest.approx(full["objective"], rel=1e-9)


def test_a_default_guess_iterate_names_the_start_given_up_before_it_only_when_there_was_one(small, tmp_path):
    """A mesh whose start resolves to the carried optimum, with an iterate kept of its solve from the default guess:
    the solve goes on from that iterate, and the record names a carried start as given up only when the iterate
    says one was (it may have been the chosen start of a version whose ``auto`` meant the default guess)."""
    from colloc_balance.solver.refinement import _refined_start_and_kept_iterate
    from colloc_balance.transcription.ocp import build_ocp

    ocp = build_ocp(small.with_intervals(12))
    nodes = ocp.nodes
    iterate = {"w": ocp.w0, "lam_g": np.zeros(len(ocp.lbg)), "lam_x": np.zeros(ocp.w0.size), "iteration": 7,
               "mu": 1e-3, "elapsed_s": 60.0}
    for after, message in ((None, "was being solved from the default guess"), ("previous mesh", "was given up")):
        ck = Checkpoint(tmp_path / str(after), "key")
        ck.save_iterate(nodes, "default guess", iterate, after)
        lines = []
        start, label, kept, given_up = _refined_start_and_kept_iterate(small, None, ocp, nodes, ck, lines.append)
        assert refined_start(small) == "previous"
        assert (start, label, kept["iteration"], given_up) == ("default", "default guess", 7, after)
        assert len(lines) == 1 and message in lines[0]


@pytest.mark.slow(seconds=30)
def test_a_mesh_interrupted_inside_its_solve_resumes_at_the_iterate_kept_and_reaches_the_same_optimum(small, tmp_path,
                                                                                                    monkeypatch):
    """A process killed inside a refined mesh's solve (hours into a 3D mesh) leaves that solve's last kept iterate: the
    resumed loop starts the mesh there, warm, says so in the mesh's record, and reaches the uninterrupted optimum."""
    from colloc_balance.solver import checkpoint as checkpoint_mod

    one_round = _one_round(small, 12)  # 12 -> 24: the carried start in one solve
    whole = solve_converged(one_round, print_level=0, log=lambda *a: None)
    full = whole.mesh_convergence["history"][-1]  # the 24-interval mesh solved through
    assert full["start"] == "previous mesh" and "failed_start" not in full
    stop_at = full["iterations"] // 2

    monkeypatch.setattr(checkpoint_mod, "ITERATE_EVERY_S", 0.0)  # every iteration's iterate handed over
    real_save = Checkpoint.save_iterate
    kept_iterations = []

    def keep_until(self, nodes_s, start, iterate, after=None):  # the process "dies" after stop_at was kept
        if iterate["iteration"] <= stop_at:
            kept_iterations.append(iterate["iteration"])
            real_save(self, nodes_s, start, iterate, after)
    monkeypatch.setattr(Checkpoint, "save_iterate", keep_until)
    ck = Checkpoint(tmp_path / "ck", "key")
    with pytest.raises(_Interrupt):  # stopped when round 1's solve returned: only its iterate stop_at is on disk
        solve_converged(one_round, print_level=0, log=_interrupt_at(2), checkpoint=ck)
    assert kept_iterations == list(range(stop_at + 1))  # counted as Ipopt counts them, from iteration 0
    assert (tmp_path / "ck" / checkpoint_mod.ITERATE_NAME).exists()
    monkeypatch.setattr(Checkpoint, "save_iterate", real_save)

    lines = []
    resumed = solve_converged(one_round, print_level=0, log=lines.append, checkpoint=Checkpoint(tmp_path / "ck", "key"))
    assert any(f"resuming this mesh's solve at iteration {stop_at}" in line for line in lines)
    rec = resumed.mesh_convergence["history"][-1]
    assert rec["resumed_at_iteration"] == stop_at and rec["success"] and rec["start"] == full["start"]
    # the same optimum, by the same path: the resumed solve holds the objective's scaling of the interrupted one.
    # Measured on this mesh: 3.5e-12 in objective, 6.5e-10 deg in the peaks, 21 iterations in all against 20.
    # Scaled at its own start instead (Ipopt's default), the resumed solve ended 1.2e-8 lower, 1.1e-6 deg away and
    # 12 iterations over: these bounds tell the two apart, with a margin of 150x or more on what is measured
    assert rec["objective"] == pytest.approx(full["objective"], rel=1e-9)
    for k, v in full["peaks"].items():
        assert rec["peaks"][k] == pytest.approx(v, abs=1e-7), k
    assert stop_at < rec["iterations"] <= full["iterations"] + 5  # the record counts both parts
    assert not (tmp_path / "ck" / checkpoint_mod.ITERATE_NAME).exists()  # gone with the mesh solved


def test_the_objective_scaling_a_resumed_solve_holds_is_the_one_ipopt_finds_at_a_start(small, tmp_path):
    """objective_gradient_scaling against Ipopt's own figure (its "objective scaling factor" line, print level 7,
    a solve of 0 iterations) at the default guess, where the objective's gradient is small, and at a perturbed
    point, where it exceeds nlp_scaling_max_gradient; and the obj_scaling_factor of a resumed solve and of a
    carried start make Ipopt, started at that point, scale the objective as it did at the default guess."""
    import re

    from colloc_balance.solver.ipopt import Solver, ipopt_options, objective_gradient_scaling
    from colloc_balance.solver.refinement import guess_objective_scaling, held_objective_scaling
    from colloc_balance.transcription.ocp import build_ocp

    problem = small.with_intervals(6)
    ocp = build_ocp(problem)
    opts = ipopt_options(ocp)
    configured = float(opts["ipopt.obj_scaling_factor"])
    rng = np.random.default_rng(0)
    away = np.clip(ocp.w0 + 0.3 * rng.standard_normal(ocp.w0.size), ocp.lbw, ocp.ubw)

    def ipopt_says(w, obj_scaling_factor=None) -> float:
        log = tmp_path / "ipopt.txt"
        log.unlink(missing_ok=True)
        problem_0 = replace(problem, solver=replace(problem.solver, max_iterations=0, ipopt={
            **problem.solver.ipopt, "output_file": str(log), "file_print_level": 7}))
        solver = Solver(build_ocp(problem_0), warm=False, print_level=0, obj_scaling_factor=obj_scaling_factor)
        solver.solve(problem_0, SimpleNamespace(w=w, lam_g=np.zeros(len(ocp.lbg)), lam_x=np.zeros(ocp.w0.size)))
        return float(re.search(r"objective scaling factor = (\S+)", log.read_text()).group(1))

    at_guess = objective_gradient_scaling(ocp, problem, ocp.w0, opts)
    at_away = objective_gradient_scaling(ocp, problem, away, opts)
    assert at_away < 0.1 * at_guess  # the case a resumed solve meets: a gradient far above the start's
    assert ipopt_says(ocp.w0) == pytest.approx(configured * at_guess, rel=1e-5)  # Ipopt prints 6 digits
    assert ipopt_says(away) == pytest.approx(configured * at_away, rel=1e-5)
    held = held_objective_scaling(ocp, problem, {"w": away, "objective_scaling": at_guess})
    assert ipopt_says(away, held) == pytest.approx(configured * at_guess, rel=1e-5)
    # a refined mesh's carried start is scaled as its own NLP's default guess is
    carried = guess_objective_scaling(ocp, problem, away)
    assert ipopt_says(away, carried) == pytest.approx(ipopt_says(ocp.w0), rel=1e-5)
