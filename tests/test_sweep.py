"""Sweep: continuation order, resumable after SIGKILL, identical to an uninterrupted run."""
from __future__ import annotations

import json
import os
import signal
import subprocess
import sys
import time
from pathlib import Path

import pytest

from colloc_balance.problem.sections import ProblemFileError
from colloc_balance.studies.sweep import run_sweep
from colloc_balance.studies.sweep import flatten
from colloc_balance.studies.sweep_file import load_sweep

PROBLEMS = Path(__file__).resolve().parent.parent / "problems"
INTERVALS = "10"  # 0.15 s intervals: each case solves in ~3 s; the sweep machinery is under test, not the answers
FIXED_MESH = {"mesh.convergence.enabled": False}  # one mesh: mesh convergence has its own tests (test_refinement.py)


def _sweep_file(tmp_path: Path) -> Path:
    f = tmp_path / "mini.yaml"
    f.write_text("format: colloc_balance.sweep/1\ncases:\n"
                 f"  - {{problem: {PROBLEMS / 'set1_trunk.yaml'}}}\n"
                 f"  - {{problem: {PROBLEMS / 'set2_cond7.yaml'}, warm_start: set1_trunk}}\n")
    return f


def _run(sweep: Path, out: Path) -> subprocess.Popen:
    return subprocess.Popen([sys.executable, "-m", "colloc_balance.cli", "sweep", str(sweep), "--out", str(out),
                             "--intervals", INTERVALS, "--set", "mesh.convergence.enabled=false"], stdout=subprocess.PIPE, stderr=subprocess.STDOUT, text=True,
                            start_new_session=True)


def test_table2_loads_in_continuation_order():
    cases = load_sweep(PROBLEMS / "table2.yaml")
    assert len(cases) == 23
    deps = {c.problem.case: c.warm_start for c in cases}
    assert deps["set1_com"] is None and deps["set2_cond1"] == "set1_com" and deps["set2_cond2"] == "set2_cond1"
    assert deps["set3_low_cond4"] == "set2_cond4" and deps["set3_high_cond7"] == "set2_cond7"


def test_bad_sweep_files(tmp_path):
    f = tmp_path / "s.yaml"
    f.write_text(f"format: colloc_balance.sweep/1\ncases:\n  - {{problem: {PROBLEMS / 'set1_com.yaml'}, "
                 "warm_start: nowhere}\n")
    with pytest.raises(ProblemFileError, match="warm_start"):
        load_sweep(f)
    f.write_text("format: other\n")
    with pytest.raises(ProblemFileError, match="format"):
        load_sweep(f)


def test_a_summary_that_is_not_a_finished_result_is_not_done(tmp_path):
    """Truncated JSON, JSON that is no object, bytes that are not text, another configuration's hash: not done,
    and no error (the case is solved again)."""
    from colloc_balance.problem.problem_file import load_problem
    from colloc_balance.studies.sweep import is_done

    problem = load_problem(Path(__file__).resolve().parent.parent / "problems" / "set1_trunk.yaml")
    folder = tmp_path / problem.case
    folder.mkdir()
    for content in (b'{"config_hash": ', b"[]", b"null", b"\xff\xfe", json.dumps({"config_hash": "x"}).encode()):
        (folder / "summary.json").write_bytes(content)
        assert not is_done(tmp_path, problem, need_solution=False), content
    (folder / "summary.json").write_text(json.dumps({"config_hash": problem.config_hash()}))
    assert is_done(tmp_path, problem, need_solution=False)


def test_flatten():
    assert flatten({"a": {"b": 1, "c": {"d": 2}}, "e": 3}) == {"a.b": 1, "a.c.d": 2, "e": 3}


@pytest.mark.slow(seconds=45)
def test_killed_sweep_resumes_without_loss(tmp_path):
    sweep = _sweep_file(tmp_path)
    # reference: an uninterrupted run
    ref_out = tmp_path / "ref"
    proc = _run(sweep, ref_out)
    assert proc.wait(timeout=900) == 0, proc.stdout.read()
    # interrupted run: SIGKILL the parent once the first case is written
    out = tmp_path / "killed"
    proc = _run(sweep, out)
    deadline = time.time() + 600
    while not (out / "set1_trunk" / "summary.json").exists():
        assert time.time() < deadline and proc.poll() is None, "first case never finished"
        time.sleep(0.5)
    os.killpg(proc.pid, signal.SIGKILL)  # parent and its worker processes
    proc.wait()
    first_mtime = (out / "set1_trunk" / "summary.json").stat().st_mtime
    assert not (out / "set2_cond7" / "summary.json").exists()
    # rerun: the finished case is skipped, the other solved; each case present once
    proc = _run(sweep, out)
    text = proc.communicate(timeout=900)[0]
    assert proc.returncode == 0, text
    assert "resuming: 1 case(s)" in text
    assert (out / "set1_trunk" / "summary.json").stat().st_mtime == first_mtime
    names = sorted(p.name for p in out.iterdir() if p.is_dir())
    assert names == ["set1_trunk", "set2_cond7"]  # no leftover temporary folders
    for case in names:
        a = json.loads((out / case / "summary.json").read_text())
        b = json.loads((ref_out / case / "summary.json").read_text())
        assert a["config_hash"] == b["config_hash"]
        # the same optimum; not bit-identical, as MUMPS's multithreaded BLAS may sum in another order
        assert a["solver"]["objective"] == pytest.approx(b["solver"]["objective"], rel=1e-9)
        # the objective is stationary at the optimum, so two optima a little apart agree in it to second order;
        # the peaks move to first order with the trajectory: 1e-6
        assert a["peaks"] == pytest.approx(b["peaks"], rel=1e-6, abs=1e-9)
    rows = (out / "sweep.csv").read_text().splitlines()
    assert len(rows) == 3
    # both starts of the warm-started case are recorded; the lower objective is the one kept
    summ = json.loads((out / "set2_cond7" / "summary.json").read_text())
    starts = [a for a in summ["attempts"] if "objective" in a]
    assert [a["start"] for a in starts] == ["warm from set1_trunk", "default guess"]
    kept = [a for a in starts if a["chosen"]]
    assert len(kept) == 1 and kept[0]["objective"] == min(a["objective"] for a in starts if a["success"])
    assert summ["solver"]["objective"] == pytest.approx(kept[0]["objective"], rel=1e-12)
    assert summ["starts"]["tried"] == 2 and summ["starts"]["chosen"] == kept[0]["start"]
    objs = [a["objective"] for a in starts if a["success"]]
    assert summ["starts"]["objective_spread_rel"] == pytest.approx((max(objs) - min(objs)) / min(objs), rel=1e-9)
    assert summ["starts"]["peak_spread"] == pytest.approx(
        {k: max(a["peaks"][k] for a in starts) - min(a["peaks"][k] for a in starts) for k in summ["peaks"]},
        rel=1e-9, abs=1e-12)


@pytest.mark.slow
def test_dask_backend_on_local_cluster(tmp_path):
    """The same sweep on a distributed.LocalCluster: same folders, same optimum as local processes."""
    distributed = pytest.importorskip("distributed")
    from colloc_balance.studies.sweep import run_sweep

    f = tmp_path / "one.yaml"
    f.write_text(f"format: colloc_balance.sweep/1\ncases:\n  - {{problem: {PROBLEMS / 'set1_trunk.yaml'}}}\n")
    with distributed.LocalCluster(n_workers=1, threads_per_worker=1, processes=True, dashboard_address=None) as cl:
        dask_out = run_sweep(f, tmp_path / "dask", intervals=int(INTERVALS), backend="dask", scheduler=cl.scheduler_address,
                             overrides=FIXED_MESH)
    local_out = run_sweep(f, tmp_path / "local", intervals=int(INTERVALS), overrides=FIXED_MESH)
    assert [s["case"] for s in dask_out] == ["set1_trunk"]
    # same optimum up to the summation order of MUMPS's multithreaded BLAS (measured 1e-13 relative)
    assert dask_out[0]["solver"]["objective"] == pytest.approx(local_out[0]["solver"]["objective"], rel=1e-9)
    assert (tmp_path / "dask" / "sweep.csv").is_file()


@pytest.mark.slow
def test_continuation_walks_one_nlp_and_resumes(tmp_path):
    """``continue`` is the sensitivity walk of a cost weight: the problem's own value (k_theta 10) first, each
    next point warm from its neighbour, and a second run keeps what the first finished."""
    from colloc_balance.studies.continuation import run_continuation

    lines = []
    args = (PROBLEMS / "set2_cond1.yaml", "k_theta", [50.0, 10.0], tmp_path)
    summ = run_continuation(*args, overrides={"mesh.convergence.enabled": False}, intervals=int(INTERVALS),
                            log=lines.append)
    assert [s["case"] for s in summ] == ["set2_cond1_k_theta_10", "set2_cond1_k_theta_50"]
    assert all(s["solver"]["success"] for s in summ)
    assert summ[1]["attempts"][0]["start"] == "warm from weights.k_theta = 10"
    assert summ[1]["weights"]["k_theta"] == 50.0
    assert (tmp_path / "set2_cond1_k_theta_50" / "solution.npz").is_file()
    assert (tmp_path / "sensitivity.csv").is_file()
    lines.clear()
    again = run_continuation(*args, overrides={"mesh.convergence.enabled": False}, intervals=int(INTERVALS),
                             log=lines.append)
    assert sum("finished before, kept" in line for line in lines) == 2
    assert [s["solver"]["objective"] for s in again] == [s["solver"]["objective"] for s in summ]
    with pytest.raises(ValueError, match="a cost weight is >= 0"):
        run_continuation(PROBLEMS / "set2_cond1.yaml", "k_theta", [10.0, -5.0], tmp_path / "neg")


def test_cold_table_lists_the_same_cases_without_continuation():
    """table2_cold.yaml: the 23 problem files of table2.yaml, each from the default guess."""
    warm = {c.problem.case: c for c in load_sweep(PROBLEMS / "table2.yaml")}
    cold = {c.problem.case: c for c in load_sweep(PROBLEMS / "table2_cold.yaml")}
    assert set(cold) == set(warm) and len(cold) == 23
    assert all(c.warm_start is None for c in cold.values())
    assert all(cold[n].problem.config_hash() == warm[n].problem.config_hash() for n in cold)


def test_a_case_kept_as_a_summary_alone_is_not_solved_again_and_its_dependant_starts_cold(tmp_path):
    """A table built over several machines keeps only the finished cases' summary.json: such a case counts as
    finished (same configuration hash), and the case it warm-starts records the continuation start as skipped
    and solves from the default guess."""
    f = _sweep_file(tmp_path)
    out = tmp_path / "out"
    run_sweep(f, out, intervals=int(INTERVALS), overrides=FIXED_MESH, only=["set1_trunk"], log=lambda *a: None)
    kept = out / "set1_trunk"
    for p in kept.iterdir():
        if p.name != "summary.json":
            p.unlink()
    before = (kept / "summary.json").read_text()
    lines: list[str] = []
    summaries = run_sweep(f, out, intervals=int(INTERVALS), overrides=FIXED_MESH, log=lines.append)
    assert any("resuming: 1 case(s)" in line for line in lines)
    assert (kept / "summary.json").read_text() == before
    summ = json.loads((out / "set2_cond7" / "summary.json").read_text())
    warm = [a for a in summ["attempts"] if a["start"] == "warm from set1_trunk"]
    assert len(warm) == 1 and warm[0]["status"].startswith("skipped") and not warm[0]["success"]
    assert summ["starts"]["chosen"] == "default guess" and summ["solver"]["success"]
    assert {s["case"] for s in summaries} == {"set1_trunk", "set2_cond7"}


def test_with_cold_starts_no_case_waits_for_its_warm_start_case(tmp_path):
    """A case's warm-start neighbour matters only to its continuation start and, with ``--first-mesh neighbour``, to
    its first mesh: with cold starts on its own mesh every case is ready at once (the table is built as fast as the
    workers allow), otherwise a case waits for its neighbour."""
    from types import SimpleNamespace

    from colloc_balance.studies.sweep import CaseOptions, _submit_ready

    cases = load_sweep(Path(__file__).resolve().parent.parent / "problems" / "table2.yaml")[:3]  # cond1 <- set1_com
    submitted = []
    backend = SimpleNamespace(slots=3, submit=lambda fn, problem, out, guess, *rest: submitted.append(
        (problem.case, guess)) or len(submitted))
    for starts, first_mesh in (("cold", "own"), ("both", "own"), ("cold", "neighbour")):
        submitted.clear()
        pending, running = list(cases), {}
        _submit_ready(pending, running, {}, backend, tmp_path, CaseOptions(starts, 0, first_mesh, 0))
        waits = not (starts == "cold" and first_mesh == "own")  # the neighbour's mesh needs the neighbour
        assert dict(submitted) == ({"set1_com": None, "set1_trunk": None} if waits else
                                   {"set1_com": None, "set1_trunk": None, "set2_cond1": None}), (starts, first_mesh)
        assert [c.problem.case for c in pending] == (["set2_cond1"] if waits else [])


def test_some_cases_with_cold_starts_come_alone_and_the_table_keeps_the_others(tmp_path):
    """``sweep --cases``: with cold starts only the named case is solved (its warm-start source is not added); the
    command counts the named cases, and sweep.csv keeps the case finished by the run before."""
    import csv

    f = _sweep_file(tmp_path)
    out = tmp_path / "out"
    run_sweep(f, out, intervals=int(INTERVALS), overrides=FIXED_MESH, only=["set1_trunk"], log=lambda *a: None)
    lines: list[str] = []
    summaries = run_sweep(f, out, intervals=int(INTERVALS), overrides=FIXED_MESH, only=["set2_cond7"],
                          starts="cold", log=lines.append)
    assert [s["case"] for s in summaries] == ["set2_cond7"]
    assert not any("also solving" in line for line in lines)
    with (out / "sweep.csv").open() as fh:
        assert [r["case"] for r in csv.DictReader(fh)] == ["set1_trunk", "set2_cond7"]
