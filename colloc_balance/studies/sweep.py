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
import time
from dataclasses import dataclass
from pathlib import Path

import numpy as np
from colloc_balance.problem.problem_file import load_problem
from colloc_balance.problem.sections import ProblemFileError
from colloc_balance.reader import read_yaml_mapping
from colloc_balance.problem.problem import Problem
from colloc_balance.output.folders import OutputFolderError, check_output_folder, remove_partial_folders
from colloc_balance.output.html import write_study_page
from colloc_balance.output.report import figure_peaks
from colloc_balance.solver.checkpoint import Checkpoint, checkpoint_folder
from colloc_balance.studies.backends import DaskBackend, LocalBackend
from colloc_balance.studies.case import attempt_record, write_checked_case

FORMAT_ID = "colloc_balance.sweep/1"


@dataclass
class SweepCase:
    problem: Problem
    warm_start: str | None


def load_sweep(path: str | Path, intervals: int | None = None, overrides: dict | None = None) -> list[SweepCase]:
    """Read a sweep file; every error names the file and the key. ``overrides`` (dotted problem
    keys -> values, ``--set``) apply to every case and enter each case's configuration hash."""
    path = Path(path)
    doc = read_yaml_mapping(path, "sweep YAML file", ProblemFileError, FORMAT_ID)
    raw = doc.get("cases")
    if not isinstance(raw, list) or not raw:
        raise ProblemFileError(path, "cases", raw, "a non-empty list of {problem: FILE, warm_start: CASE}")
    cases: list[SweepCase] = []
    for i, c in enumerate(raw):
        if not isinstance(c, dict) or not isinstance(c.get("problem"), str):
            raise ProblemFileError(path, f"cases[{i}].problem", c, "the path of a problem file")
        unknown = set(c) - {"problem", "warm_start"}
        if unknown:
            raise ProblemFileError(path, f"cases[{i}].{sorted(unknown)[0]}", c, "only problem and warm_start")
        problem_file = path.parent / c["problem"]
        if not problem_file.is_file():
            raise ProblemFileError(path, f"cases[{i}].problem", c["problem"],
                                   "the path of an existing problem file, relative to the sweep file")
        try:
            p = load_problem(problem_file, overrides)
        except ProblemFileError as exc:
            raise ProblemFileError(path, f"cases[{i}].problem", c["problem"], f"a valid problem file; {exc}") from exc
        if intervals:
            p = p.with_intervals(intervals)
        cases.append(SweepCase(p, c.get("warm_start")))
    names = [c.problem.case for c in cases]
    for i, c in enumerate(cases):
        if c.problem.case in names[:i]:
            raise ProblemFileError(path, f"cases[{i}].problem", c.problem.case,
                                   f"each case once (also cases[{names.index(c.problem.case)}])")
        if c.warm_start is not None and c.warm_start not in names:
            raise ProblemFileError(path, f"cases[{i}].warm_start", c.warm_start, f"one of the listed cases {names}")
    _check_acyclic(path, cases)
    return cases


def _check_acyclic(path, cases: list[SweepCase]) -> None:
    deps = {c.problem.case: c.warm_start for c in cases}
    for start in deps:
        seen, node = set(), start
        while node is not None:
            if node in seen:
                raise ProblemFileError(path, "cases", start, "warm_start links without a cycle")
            seen.add(node)
            node = deps[node]


def is_done(out: Path, problem: Problem, need_solution: bool = True) -> bool:
    """True when ``out/<case>`` holds a finished result of exactly this configuration: its summary.json and, when
    ``need_solution``, its solution.npz. A sweep asks for the summary alone: a table built over several machines
    keeps only the summaries, and a case warm-started from such a neighbour starts from the default guess alone,
    and says so."""
    f = out / problem.case / "summary.json"
    if not f.is_file() or (need_solution and not (out / problem.case / "solution.npz").is_file()):
        return False
    try:
        return json.loads(f.read_text()).get("config_hash") in problem.known_hashes()
    except (json.JSONDecodeError, OSError):
        return False


#: Which starts a sweep tries for each case: ``both`` (the continuation from the sweep file's
#: warm_start case and the default guess, the lower objective kept), ``continuation`` (the warm start,
#: the default guess only when it fails), ``cold`` (the default guess only).
STARTS = ("both", "continuation", "cold")
#: On which mesh a warm-started case's starts are solved when its mesh converges: ``own`` (the problem's own
#: first mesh, e.g. 50 uniform intervals; the default) or ``neighbour`` (the coarser of the two meshes on which its
#: ``warm_start`` case's loop ended, so the loop goes on from a mesh that already resolves the response).
FIRST_MESHES = ("own", "neighbour")


def _solve_case(problem: Problem, out: str, guess_dir: str | None, starts: str = "both",
                multistart: int = 0, first_mesh: str = "own", print_level: int = 0) -> dict:
    """Worker: solve one case from each of its starts on its first mesh (``best_first_mesh``), converge the
    best one's mesh (when on), re-check it and write its folder with every attempt recorded. With mesh
    convergence on, every mesh solved is checkpointed under ``out/.checkpoints/<case>``, and a case that was
    interrupted resumes at the last mesh it had solved (its starts are not solved again). ``print_level``: Ipopt's,
    for every solve of the case."""
    from colloc_balance.solver.refinement import solve_converged

    converge = problem.mesh.convergence.enabled
    key = (f"{problem.config_hash()} starts={starts} multistart={multistart} "
           f"warm_start={None if guess_dir is None else Path(guess_dir).name}"
           + ("" if first_mesh == "own" else f" first_mesh={first_mesh}"))  # (own: the key of earlier versions)
    ck = Checkpoint(checkpoint_folder(out, problem.case), key) if converge else None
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
                                     label=label, checkpoint=ck)
    summ = write_checked_case(out, problem, chosen, attempts)
    if ck is not None:
        ck.remove()
    return summ


def neighbour_start_nodes(folder: Path) -> np.ndarray | None:
    """Node times (s) of the coarser of the two meshes on which a finished case's mesh loop ended (its only
    mesh when it solved one); None when its summary does not record them (a loop off, an older folder)."""
    try:
        history = json.loads((folder / "summary.json").read_text())["mesh"]["history"]
    except (OSError, json.JSONDecodeError, KeyError, TypeError):
        return None
    rec = history[-2] if len(history) >= 2 else (history[-1] if history else None)
    if not rec or "nodes_s" not in rec:
        return None
    return np.asarray(rec["nodes_s"], float)


def starting_mesh_problem(problem: Problem, guess_dir: str | None) -> Problem:
    """``problem`` on the mesh its starts are solved on: its ``warm_start`` neighbour's (``neighbour_start_nodes``)
    when there is one that fits this problem's window and delay, its own mesh otherwise."""
    from colloc_balance.solver.refinement import own_nodes

    if guess_dir is None:
        return problem
    nodes = neighbour_start_nodes(Path(guess_dir))
    if nodes is None:
        return problem
    on_it = problem.with_nodes(nodes)
    try:
        own_nodes(on_it)  # raises when the nodes miss this problem's window ends, delay end or terminal window
    except ValueError:
        return problem
    return on_it


def best_first_mesh(problem: Problem, guess_dir: str | None, starts: str, multistart: int, print_level: int = 0):
    """(the lowest successful optimum on the problem's first mesh, every attempt's record, the chosen start's
    label): the continuation from the ``warm_start`` case's optimum carried onto it, the default guess, and
    ``multistart`` random starts, as ``starts`` asks."""
    from colloc_balance.transcription.ocp import build_ocp
    from colloc_balance.solver.ipopt import Solver

    ocp = build_ocp(problem)
    attempts, candidates = [], []
    if guess_dir is not None and starts != "cold" and not (Path(guess_dir) / "solution.npz").is_file():
        attempts.append({"start": f"warm from {Path(guess_dir).name}", "status": "skipped: its solution is not kept "
                         "(a summary only)", "success": False, "iterations": 0, "wall_time_s": 0.0})
    elif guess_dir is not None and starts != "cold":
        label = f"warm from {Path(guess_dir).name}"
        sol = _continuation_start(problem, ocp, Path(guess_dir), print_level)
        if sol is None:
            attempts.append({"start": label, "status": "skipped: other NLP size", "success": False, "iterations": 0,
                             "wall_time_s": 0.0})
        else:
            candidates.append(sol)
            attempts.append(attempt_record(label, sol))
    if starts != "continuation" or not any(c.success for c in candidates):
        sol = Solver(ocp, print_level=print_level).solve(problem)
        candidates.append(sol)
        attempts.append(attempt_record("default guess", sol))
    for k in range(multistart):
        w0 = random_start(ocp, k + 1)
        sol = Solver(ocp, print_level=print_level).solve(problem, _GuessSolution(w0, np.zeros(len(ocp.lbg)), np.zeros(len(ocp.lbw))))
        candidates.append(sol)
        attempts.append(attempt_record(f"random start {k + 1} (seed {k + 1})", sol))
    ok = [i for i, c in enumerate(candidates) if c.success]
    best = min(ok, key=lambda i: candidates[i].objective) if ok else len(candidates) - 1
    tried = [a for a in attempts if "objective" in a]
    for i, a in enumerate(tried):
        a["chosen"] = i == best
    return candidates[best], attempts, tried[best]["start"]


def load_guess(folder: Path):
    """(primal-dual solution, mesh nodes (s) or None) of a finished case folder."""
    data = np.load(folder / "solution.npz")
    nodes = data["nodes_s"] if "nodes_s" in data.files else None
    return _GuessSolution(data["w"], data["lam_g"], data["lam_x"]), nodes


def _continuation_start(problem: Problem, ocp, folder: Path, print_level: int = 0):
    """The case solved on its first mesh from the optimum in ``folder`` (a neighbouring case): used as it is
    when it is of the same mesh, carried over (primal and dual) from its own mesh otherwise. None when it
    fits no NLP of this problem (another model or formulation)."""
    from colloc_balance.transcription.ocp import build_ocp
    from colloc_balance.solver.carry_over import carry_over
    from colloc_balance.solver.ipopt import Solver, solution_from_vectors

    guess, nodes = load_guess(folder)
    if nodes is None or (len(nodes) == len(ocp.nodes) and np.allclose(nodes, ocp.nodes)):
        if guess.w.shape != ocp.w0.shape:
            return None
        return Solver(ocp, warm=True, print_level=print_level).solve(problem, guess)
    own = problem.with_nodes(nodes)
    own_ocp = build_ocp(own)
    if guess.w.shape != own_ocp.w0.shape:
        return None
    neighbour = solution_from_vectors(own_ocp, own, guess.w, guess.lam_g, guess.lam_x)
    mu = problem.mesh.convergence.warm_mu_init
    return Solver(ocp, warm=True, print_level=print_level, mu_init=mu).solve(problem, carry_over(neighbour, ocp))


def random_start(ocp, seed: int) -> np.ndarray:
    """The default guess with the free excitations drawn uniformly in [lower activation bound, 0.5]; a feedback
    law's gains drawn uniformly in [0, 1] per signal scale instead (its excitations follow from them)."""
    rng = np.random.default_rng(seed)
    x, u, e, ec = ocp.layout.split(ocp.w0.copy())
    gains = np.asarray(ocp.layout.gains(ocp.w0))
    if ocp.layout.n_gains:
        gains = rng.uniform(0.0, 1.0, size=gains.shape)
    else:
        e = rng.uniform(ocp.problem.bounds.activation[0], 0.5, size=np.shape(e))
    return ocp.layout.pack(x, u, e, ec if ocp.layout.free_constant else None, gains, ocp.layout.sensed(ocp.w0),
                           ocp.layout.feedforward(ocp.w0))


@dataclass
class _GuessSolution:
    w: np.ndarray
    lam_g: np.ndarray
    lam_x: np.ndarray


def flatten(summ: dict, prefix: str = "") -> dict:
    out = {}
    for k, v in summ.items():
        key = f"{prefix}{k}"
        if isinstance(v, dict):
            out.update(flatten(v, key + "."))
        elif not isinstance(v, list):
            out[key] = v
    return out


def write_sweep_csv(out: Path, cases: list[SweepCase]) -> Path:
    rows = []
    for c in cases:
        f = out / c.problem.case / "summary.json"
        if f.is_file():
            rows.append(flatten(json.loads(f.read_text())))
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
    """Where each running case's mesh loop is, read from its checkpoint: ``case: mesh k (N intervals)``;
    a case without one is still solving its first mesh."""
    parts = []
    for name in names:
        try:
            history = json.loads((checkpoint_folder(out, name) / "state.json").read_text()).get("history") or []
        except (OSError, json.JSONDecodeError):
            history = []
        parts.append(f"{name}: " + (f"mesh {len(history)} ({history[-1]['intervals']} intervals) solved"
                                    if history else "first mesh"))
    return "; ".join(parts)


#: errno values that mean the output folder itself is the problem (the sweep stops).
OUTPUT_ERRNOS = {errno.ENOSPC, errno.EDQUOT, errno.EACCES, errno.EROFS, errno.EPERM}


def _record_failure(out: Path, name: str, exc: BaseException, log) -> None:
    (out / f"{name}.error.txt").write_text(f"{type(exc).__name__}: {exc}\n")
    log(f"  {name}: FAILED ({type(exc).__name__}: {exc}); see {out / (name + '.error.txt')}")


def finished_cases(out: str | Path, cases: list[SweepCase]) -> list[str]:
    """Cases of ``cases`` whose finished result of the same configuration is in ``out``."""
    return [c.problem.case for c in cases if is_done(Path(out), c.problem, need_solution=False)]


def select_cases(cases: list[SweepCase], only: list[str] | None, log=print) -> list[SweepCase]:
    """The cases named in ``only`` and every case their warm starts depend on (so the continuation
    is the sweep file's); all cases when ``only`` is None."""
    if only is None:
        return cases
    by_name = {c.problem.case: c for c in cases}
    unknown = [n for n in only if n not in by_name]
    if unknown:
        raise ValueError(f"cases {unknown}: not in the sweep file (its cases: {', '.join(by_name)})")
    keep = set()
    for name in only:
        while name is not None and name not in keep:
            keep.add(name)
            name = by_name[name].warm_start
    extra = sorted(keep - set(only))
    if extra:
        log(f"also solving {', '.join(extra)}: the listed cases are warm-started from them")
    return [c for c in cases if c.problem.case in keep]


def run_sweep(path: str | Path, out: str | Path, workers: int = 1, intervals: int | None = None,
              backend: str = "local", scheduler=None, log=print, overrides: dict | None = None,
              only: list[str] | None = None, starts: str = "both", multistart: int = 0,
              first_mesh: str = "own", print_level: int = 0) -> list[dict]:
    """Solve every case of a sweep file in continuation order; returns the summaries.

    ``backend`` "local" (worker processes) or "dask" (``scheduler`` address or client); the order,
    the resume rule and the result folders are the same for both. ``overrides``: dotted problem
    keys set on every case (see ``load_sweep``). ``starts`` (``STARTS``) and ``multistart`` (random
    starts per case): which starts each case tries; the lowest successful objective is kept. ``first_mesh``
    (``FIRST_MESHES``): the mesh a warm-started case's starts are solved on when its mesh converges.
    ``print_level``: Ipopt's output of every solve (0: the progress lines alone)."""
    if starts not in STARTS:
        raise ValueError(f"starts {starts!r}: expected one of {STARTS}")
    if first_mesh not in FIRST_MESHES:
        raise ValueError(f"first_mesh {first_mesh!r}: expected one of {FIRST_MESHES}")
    if multistart < 0:
        raise ValueError(f"multistart {multistart}: expected an integer >= 0")
    cases = select_cases(load_sweep(path, intervals, overrides), only, log)
    out = check_output_folder(out, n_cases=len(cases), n_points=max(c.problem.n_points for c in cases))
    remove_partial_folders(out)
    by_name = {c.problem.case: c for c in cases}
    status: dict[str, str] = {}
    for c in cases:
        if is_done(out, c.problem, need_solution=False):
            status[c.problem.case] = "done"
    done_before = len(status)
    if status:
        log(f"resuming: {len(status)} case(s) already finished with the same configuration")
    t0 = time.perf_counter()
    pending = [c for c in cases if c.problem.case not in status]
    failed = 0
    ex = DaskBackend(scheduler, workers) if backend == "dask" else LocalBackend(workers)
    finished_cleanly = False
    try:
        running: dict = {}
        last = -1.0
        while pending or running:
            for c in list(pending):
                if len(running) >= ex.slots:
                    break
                dep = c.warm_start
                if dep is not None and status.get(dep) not in ("done", "failed"):
                    continue  # wait for the case that warm-starts this one
                guess = str(out / dep) if dep is not None and status.get(dep) == "done" else None
                running[ex.submit(_solve_case, c.problem, str(out), guess, starts, multistart,
                                  first_mesh, print_level)] = c.problem.case
                pending.remove(c)
            if not running:
                break
            now = time.perf_counter()
            if now - last > 10.0:
                _progress(sum(v == "done" for v in status.values()), len(running), failed, len(cases), t0, log,
                          done_before, running_detail(out, sorted(running.values())))
                last = now
            finished = [f for f in running if f.done()]
            if not finished:
                time.sleep(0.2)
                continue
            for fut in finished:
                name = running.pop(fut)
                try:
                    summ = fut.result()
                except Exception as exc:  # a crashed case is recorded, the sweep goes on ...
                    if isinstance(exc, OSError) and exc.errno in OUTPUT_ERRNOS:  # ... unless the folder is the problem
                        raise OutputFolderError(
                            f"{out}: writing {name} failed ({exc.strerror}); stopped. Finished cases are kept; "
                            "free space or fix the folder and run the same command to resume") from exc
                    summ = None
                    status[name] = "failed"
                    failed += 1
                    _record_failure(out, name, exc, log)
                if summ is not None:
                    status[name] = "done"
                    if not summ["solver"]["success"]:
                        failed += 1
                    conv = summ["mesh"].get("convergence")
                    mesh = f"{summ['mesh']['intervals']} intervals" + (
                        "" if conv is None else (", converged" if conv["converged"] else ", mesh NOT converged"))
                    log(f"  {name}: {summ['solver']['status']}, {summ['solver']['iterations']} iterations, "
                        f"{summ['solver']['wall_time_s']:.1f} s, {mesh}; collocation "
                        f"{'accepted' if summ['acceptance']['collocation']['accepted'] else 'REJECTED'}, forward "
                        f"{'accepted' if summ['acceptance']['forward']['accepted'] else 'REJECTED'}")
                write_sweep_csv(out, cases)
                last = -1.0
        finished_cleanly = True
    finally:
        if finished_cleanly:
            ex.close()
        else:  # Ctrl-C, a full disk: stop the workers now, keep what is finished
            ex.abort()
            try:
                write_sweep_csv(out, cases)
            except OSError:  # a full disk may not take the table either; the case folders are what counts
                pass
    _progress(sum(v == "done" for v in status.values()), 0, failed, len(cases), t0, log, done_before)
    csv_path = write_sweep_csv(out, cases)
    done = {n: json.loads((out / n / "summary.json").read_text()) for n in by_name
            if (out / n / "summary.json").is_file()}
    figures = [figure_peaks(done, out / "peaks.png")] if done else []
    page = write_study_page(out, f"Sweep {Path(path).name}", cases={n: out / n for n in done}, figures=figures)
    log(f"wrote {csv_path} and {page}")
    return list(done.values())
