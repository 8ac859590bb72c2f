"""Sweeps: many cases in continuation order, in parallel processes, resumable.

A sweep file lists problem files and, for each, the case whose solution warm-starts it:

    format: colloc_balance.sweep/1
    cases:
      - {problem: set1_com.yaml}
      - {problem: set2_cond1.yaml, warm_start: set1_com}

Cases whose dependency is finished run in parallel worker processes. Each finished case is
written atomically to ``OUT/<case>/`` with its configuration hash (problem and model content)
and its primal-dual solution (``solution.npz``); a rerun skips cases whose hash matches and
re-solves changed ones, so a killed sweep loses only the cases that were running.
A warm start that fails is retried from the default guess; both attempts are recorded.
"""
from __future__ import annotations

import csv
import errno
import json
import os
import shutil
import time
from pathlib import Path
from typing import NamedTuple

from colloc_balance.problem.problem import Problem
from colloc_balance.output.folders import OutputFolderError, check_output_folder, remove_partial_folders
from colloc_balance.output.html import write_study_page
from colloc_balance.output.report import figure_peaks
from colloc_balance.solver.checkpoint import Checkpoint, checkpoint_folder
from colloc_balance.solver.live import describe, live_file, read_live, reporting_to
from colloc_balance.studies.backends import DaskBackend, LocalBackend
from colloc_balance.studies.case import keyed_checkpoint, write_checked_case
from colloc_balance.studies.starts import FIRST_MESHES, STARTS, best_first_mesh, starting_mesh_problem
from colloc_balance.studies.sweep_file import SweepCase, load_sweep, select_cases


def is_done(out: Path, problem: Problem, need_solution: bool = True) -> bool:
    """True when ``out/<case>`` holds a finished result of exactly this configuration: its summary.json and, when
    ``need_solution``, its solution.npz. A sweep asks for the summary alone: a table built over several machines
    keeps only the summaries, and a case warm-started from such a neighbour starts from the default guess alone,
    and says so."""
    if need_solution and not (out / problem.case / "solution.npz").is_file():
        return False
    return finished_summary(out, problem) is not None


def finished_summary(out: Path, problem: Problem) -> dict | None:
    """``out/<case>/summary.json`` read, when it is a finished result of exactly this configuration; else None."""
    try:
        summ = json.loads((out / problem.case / "summary.json").read_text())
    except (ValueError, OSError):  # absent, truncated JSON, bytes that are not text
        return None
    return summ if isinstance(summ, dict) and summ.get("config_hash") in problem.known_hashes() else None


def _solve_case(problem: Problem, out: str, guess_dir: str | None, starts: str = "both",
                multistart: int = 0, first_mesh: str = "own", print_level: int = 0) -> dict:
    """Worker: solve one case from each of its starts on its first mesh (``best_first_mesh``), converge the
    best one's mesh (when on), re-check it and write its folder with every attempt recorded. With mesh
    convergence on, every mesh solved is checkpointed under ``out/.checkpoints/<case>``, and a case that was
    interrupted resumes at the last mesh it had solved (its starts are not solved again). ``print_level``: Ipopt's,
    for every solve of the case."""
    with reporting_to(live_file(out, problem.case)):  # the progress line shows the running solve's iterations
        return _solve_case_reporting(problem, out, guess_dir, starts, multistart, first_mesh, print_level)


def sweep_checkpoint(out: str | Path, problem: Problem, guess_dir: str | None, starts: str = "both",
                     multistart: int = 0, first_mesh: str = "own") -> Checkpoint:
    """The mesh-loop checkpoint of a sweep case (``out/.checkpoints/<case>``), keyed by its configuration hash and
    how its starts were chosen; the same problem's earlier hashes are accepted too."""
    how = (f" starts={starts} multistart={multistart} warm_start={None if guess_dir is None else Path(guess_dir).name}"
           + ("" if first_mesh == "own" else f" first_mesh={first_mesh}"))  # (own: the key of earlier versions)
    return keyed_checkpoint(out, problem, how)


def _solve_case_reporting(problem: Problem, out: str, guess_dir: str | None, starts: str, multistart: int,
                          first_mesh: str, print_level: int) -> dict:
    """``_solve_case`` within its live report."""
    from colloc_balance.solver.refinement import solve_converged

    converge = problem.mesh.convergence.enabled
    ck = sweep_checkpoint(out, problem, guess_dir, starts, multistart, first_mesh) if converge else None
    if ck is not None and ck.has_mesh and ck.attempts is not None:  # an interrupted case: go on where it stopped
        attempts = ck.attempts
        chosen = solve_converged(problem, print_level=print_level, log=lambda *a: None, checkpoint=ck)
    else:
        first = starting_mesh_problem(problem, guess_dir) if converge and first_mesh == "neighbour" else problem
        chosen, attempts, label = best_first_mesh(first, guess_dir, starts, multistart, print_level)
        if first is not problem:
            label += f", on the {first.mesh.intervals}-interval mesh of {Path(guess_dir).name}"
        if converge and chosen.success:
            ck.save_attempts(attempts)
            chosen = solve_converged(problem, print_level=print_level, log=lambda *a: None, start_solution=chosen,
                                     label=label, checkpoint=ck,
                                     default_guess_iterations=losing_default_guess_iterations(attempts))
    summ = write_checked_case(out, problem, chosen, attempts)
    if ck is not None:
        ck.remove()
    return summ


def losing_default_guess_iterations(attempts: list[dict]) -> int | None:
    """The iterations of a first mesh's successful solve from the default guess that another start beat (None when
    the default guess won, failed or was not tried): the measure of the refined meshes' carried budget."""
    lost = [a for a in attempts if a.get("start") == "default guess" and a.get("success") and not a.get("chosen")]
    return int(lost[0]["iterations"]) if lost else None


def flatten(summ: dict, prefix: str = "") -> dict:
    out = {}
    for k, v in summ.items():
        key = f"{prefix}{k}"
        if isinstance(v, dict):
            out.update(flatten(v, key + "."))
        elif not isinstance(v, list):
            out[key] = v
    return out


def write_sweep_csv(out: Path, cases: list[SweepCase], done: dict[str, dict] | None = None) -> Path:
    """``OUT/sweep.csv``: one flattened row per case of ``cases`` finished with its current configuration (a
    summary left by another configuration is not this sweep's result); ``done``: those summaries, if read already
    (``finished_summaries``)."""
    rows = [flatten(s) for s in (finished_summaries(out, cases) if done is None else done).values()]
    keys: list[str] = []
    for r in rows:
        keys += [k for k in r if k not in keys]
    path = out / "sweep.csv"
    tmp = path.with_suffix(".csv.tmp")
    with tmp.open("w", newline="") as fh:
        w = csv.DictWriter(fh, fieldnames=keys)
        w.writeheader()
        w.writerows(rows)
    os.replace(tmp, path)
    return path


def _progress(done: int, running: int, failed: int, total: int, t0: float, log, done_before: int = 0,
              detail: str = "") -> None:
    """The sweep's progress line; the ETA (s) from the cases finished in this run (``done_before`` were
    finished by an earlier run), ``detail`` appended (where the running cases' mesh loops are)."""
    elapsed = time.perf_counter() - t0
    finished = done + failed
    here = finished - done_before
    eta = (elapsed / here * (total - finished)) if here > 0 else float("nan")
    bar = "#" * int(30 * finished / total)
    log(f"[{bar:<30}] done {done}/{total}  running {running}  failed {failed}  elapsed {elapsed:6.0f} s  "
        f"ETA {'?' if eta != eta else f'{eta:.0f} s'}" + (f"  {detail}" if detail else ""))


def running_detail(out: Path, names: list[str]) -> str:
    """Where each running case's mesh loop is, read from its checkpoint: ``case: mesh k (N intervals) solved``,
    or ``first mesh`` before one is; then, from the worker's live report, the solve running now (``, now 400
    intervals: iteration 87, objective ..., infeasibility ...``)."""
    parts = []
    for name in names:
        try:
            history = json.loads((checkpoint_folder(out, name) / "state.json").read_text()).get("history") or []
        except (OSError, json.JSONDecodeError):
            history = []
        where = f"mesh {len(history)} ({history[-1]['intervals']} intervals) solved" if history else "first mesh"
        report = read_live(live_file(out, name))
        parts.append(f"{name}: {where}" + (f", now {describe(report)}" if report else ""))
    return "; ".join(parts)


#: errno values that mean the output folder itself is the problem (the sweep stops).
OUTPUT_ERRNOS = {errno.ENOSPC, errno.EDQUOT, errno.EACCES, errno.EROFS, errno.EPERM}


def _record_failure(out: Path, name: str, exc: BaseException, log) -> None:
    """``OUT/<case>.error.txt``: the error and where it was raised (a worker's traceback included), and a log line."""
    import traceback

    where = "".join(traceback.format_exception(exc))
    (out / f"{name}.error.txt").write_text(f"{type(exc).__name__}: {exc}\n\n{where}")
    log(f"  {name}: FAILED ({type(exc).__name__}: {exc}); see {out / (name + '.error.txt')}")


def finished_cases(out: str | Path, cases: list[SweepCase]) -> list[str]:
    """Cases of ``cases`` whose finished result of the same configuration is in ``out``."""
    return list(finished_summaries(Path(out), cases))


def finished_summaries(out: Path, cases: list[SweepCase]) -> dict[str, dict]:
    """The summaries of the cases of ``cases`` (in their order) whose finished result of the same configuration is
    in ``out``, each file read once."""
    found = ((c.problem.case, finished_summary(out, c.problem)) for c in cases)
    return {name: summ for name, summ in found if summ is not None}


def run_sweep(path: str | Path, out: str | Path, workers: int = 1, intervals: int | None = None,
              backend: str = "local", scheduler=None, log=print, overrides: dict | None = None,
              only: list[str] | None = None, starts: str = "both", multistart: int = 0,
              first_mesh: str = "own", print_level: int = 0, only_named_by: str = "--cases") -> list[dict]:
    """Solve every case of a sweep file in continuation order; returns the summaries of the selected cases, in
    order (a case that raised: ``crash_record``, whose solver did not succeed).

    ``backend`` "local" (worker processes) or "dask" (``scheduler`` address or client); the order,
    the resume rule and the result folders are the same for both. ``overrides``: dotted problem
    keys set on every case (see ``load_sweep``). ``starts`` (``STARTS``) and ``multistart`` (random
    starts per case): which starts each case tries; the lowest successful objective is kept. ``first_mesh``
    (``FIRST_MESHES``): the mesh a warm-started case's starts are solved on when its mesh converges.
    ``print_level``: Ipopt's output of every solve (0: the progress lines alone). ``only``: the cases to solve
    (``select_cases``), named by ``only_named_by`` (for the error that names an unknown one)."""
    _check_sweep_options(starts, first_mesh, multistart)
    every = load_sweep(path, intervals, overrides)
    cases = select_cases(every, only, log, warm_starts=not (starts == "cold" and first_mesh == "own"),
                         asked_by=only_named_by, sweep_name=Path(path).name)
    out = check_output_folder(out, n_cases=len(cases), n_points=max(c.problem.n_points for c in cases))
    remove_partial_folders(out)
    # the sweep's table and page keep the cases not selected this time that are finished in ``out``
    selected = {c.problem.case for c in cases}
    shown = [c for c in every if c.problem.case in selected or is_done(out, c.problem, need_solution=False)]
    status = {c.problem.case: "done" for c in cases if is_done(out, c.problem, need_solution=False)}
    if status:
        log(f"resuming: {len(status)} case(s) already finished with the same configuration")
    ex = DaskBackend(scheduler, workers) if backend == "dask" else LocalBackend(workers)
    options = CaseOptions(starts, multistart, first_mesh, print_level)
    for name in status:  # finished with this configuration: an earlier run's crash of it is history
        _forget_error(out, name)
    tally = {"failed": 0, "done_before": len(status), "t0": time.perf_counter(), "recorded": {}}
    finished_cleanly = False
    try:
        _run_pending(cases, shown, out, status, ex, options, tally, log)
        finished_cleanly = True
    finally:
        if finished_cleanly:
            ex.close()
            shutil.rmtree(out / ".live", ignore_errors=True)  # no worker is running: no report is current
        else:  # Ctrl-C, a full disk: stop the workers now, keep what is finished
            ex.abort()
            try:
                write_sweep_csv(out, shown)
            except OSError:  # a full disk may not take the table either; the case folders are what counts
                pass
    _progress(sum(v == "done" for v in status.values()), 0, tally["failed"], len(cases), tally["t0"], log,
              tally["done_before"])
    done = _write_sweep_outputs(path, out, shown, log)
    recorded = tally["recorded"]  # what this run's cases returned, whatever is on disk now
    return [recorded.get(n) or done.get(n) or crash_record(out, n) for n in (c.problem.case for c in cases)]


def crash_record(out: Path, name: str) -> dict:
    """What ``run_sweep`` returns for a case that raised instead of finishing: no summary, a failed solver and
    where the error is."""
    return {"case": name, "solver": {"success": False, "status": "crashed",
                                     "error_file": str(out / f"{name}.error.txt")}}


class CaseOptions(NamedTuple):
    """How every case of a sweep is solved: ``_solve_case``'s arguments after the case's own."""

    starts: str
    multistart: int
    first_mesh: str
    print_level: int


def _check_sweep_options(starts: str, first_mesh: str, multistart: int) -> None:
    if starts not in STARTS:
        raise ValueError(f"starts {starts!r}: expected one of {STARTS}")
    if first_mesh not in FIRST_MESHES:
        raise ValueError(f"first_mesh {first_mesh!r}: expected one of {FIRST_MESHES}")
    if multistart < 0:
        raise ValueError(f"multistart {multistart}: expected an integer >= 0")


def _run_pending(cases: list[SweepCase], shown: list[SweepCase], out: Path, status: dict, ex, options: CaseOptions,
                 tally: dict, log) -> None:
    """Submit every case whose warm-start case has ended, as slots free up, and record each as it ends (in
    sweep.csv with the ``shown`` cases), until none is left; ``status`` (case -> done | failed) and
    ``tally["failed"]`` are updated in place."""
    pending = [c for c in cases if c.problem.case not in status]
    running: dict = {}
    last = -1.0
    while pending or running:
        _submit_ready(pending, running, status, ex, out, options)
        if not running:
            break
        now = time.perf_counter()
        if now - last > 10.0:
            _progress(sum(v == "done" for v in status.values()), len(running), tally["failed"], len(cases),
                      tally["t0"], log, tally["done_before"], running_detail(out, sorted(running.values())))
            last = now
        finished = [f for f in running if f.done()]
        if not finished:
            time.sleep(0.2)
            continue
        for fut in finished:
            name = running.pop(fut)
            tally["failed"] += _record_result(fut, name, out, status, log, tally["recorded"])
            write_sweep_csv(out, shown)
            last = -1.0


def _submit_ready(pending: list[SweepCase], running: dict, status: dict, ex, out: Path, options: CaseOptions) -> None:
    """Submit the pending cases whose warm-start case has ended (done or failed), while slots are free; with cold
    starts on the case's own first mesh no case waits for another."""
    for c in list(pending):
        if len(running) >= ex.slots:
            break
        dep = None if options.starts == "cold" and options.first_mesh == "own" else c.warm_start
        if dep is not None and status.get(dep) not in ("done", "failed"):
            continue  # wait for the case that warm-starts this one
        guess = str(out / dep) if dep is not None and status.get(dep) == "done" else None
        running[ex.submit(_solve_case, c.problem, str(out), guess, *options)] = c.problem.case
        pending.remove(c)


def _record_result(fut, name: str, out: Path, status: dict, log, recorded: dict) -> int:
    """Record one ended case in ``status``, its summary in ``recorded`` and a log line; 1 when it failed (crashed or
    not solved), else 0. A failure to write the output folder stops the sweep."""
    try:
        summ = fut.result()
    except Exception as exc:  # a crashed case is recorded, the sweep goes on ...
        if isinstance(exc, OSError) and exc.errno in OUTPUT_ERRNOS:  # ... unless the folder is the problem
            raise OutputFolderError(
                f"{out}: writing {name} failed ({exc.strerror}); stopped. Finished cases are kept; "
                "free space or fix the folder and run the same command to resume") from exc
        status[name] = "failed"
        _record_failure(out, name, exc, log)
        return 1
    status[name] = "done"
    recorded[name] = summ
    _forget_error(out, name)
    log(_case_line(name, summ))
    return 0 if summ["solver"]["success"] else 1


def _forget_error(out: Path, name: str) -> None:
    """Remove ``OUT/<case>.error.txt`` of a case now finished (a file that will not go is only a stale note)."""
    try:
        (out / f"{name}.error.txt").unlink(missing_ok=True)
    except OSError:
        pass


def _case_line(name: str, summ: dict) -> str:
    """The log line of a finished case: status, iterations, time, mesh, verdicts."""
    conv = summ["mesh"].get("convergence")
    mesh = f"{summ['mesh']['intervals']} intervals" + (
        "" if conv is None else (", converged" if conv["converged"] else ", mesh NOT converged"))
    return (f"  {name}: {summ['solver']['status']}, {summ['solver']['iterations']} iterations, "
            f"{summ['solver']['wall_time_s']:.1f} s, {mesh}; collocation "
            f"{'accepted' if summ['acceptance']['collocation']['accepted'] else 'REJECTED'}, forward "
            f"{'accepted' if summ['acceptance']['forward']['accepted'] else 'REJECTED'}")


def _write_sweep_outputs(path, out: Path, cases: list[SweepCase], log) -> dict[str, dict]:
    """sweep.csv, the peaks figure and the sweep's page of the finished cases of ``cases``; their summaries by
    case."""
    done = finished_summaries(out, cases)
    csv_path = write_sweep_csv(out, cases, done)
    figures = [figure_peaks(done, out / "peaks.png")] if done else []
    page = write_study_page(out, f"Sweep {Path(path).name}", cases={n: out / n for n in done}, figures=figures)
    log(f"wrote {csv_path} and {page}")
    return done
