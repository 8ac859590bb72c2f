"""One case end to end: build, solve, forward re-check, write the result folder; and the record of
each start a case was solved from (``attempts`` in summary.json), shared by sweeps and sensitivity."""
from __future__ import annotations

from pathlib import Path

from colloc_balance.output.folders import check_output_folder, remove_partial_folders
from colloc_balance.problem.problem_file import load_problem
from colloc_balance.problem.problem import Problem
from colloc_balance.output.terminal import format_summary
from colloc_balance.solver.ipopt import Solution
from colloc_balance.solver.solve import solve


def attempt_record(label: str, sol) -> dict:
    """One start of a case as recorded in summary.json ``attempts`` (with mesh convergence: summed over
    its meshes, and its final mesh size)."""
    from colloc_balance.solver.refinement import mesh_totals
    from colloc_balance.transcription.outcomes import peaks

    iterations, wall = mesh_totals(sol)
    rec = {"start": label, "status": sol.status, "success": bool(sol.success), "iterations": iterations,
           "wall_time_s": wall, "objective": float(sol.objective), "peaks": peaks(sol),
           "intervals": int(len(sol.ocp.nodes) - 1)}
    if sol.mesh_convergence is not None:
        rec["mesh_converged"] = bool(sol.mesh_convergence["converged"])
    return rec


def solve_with_fallback(problem: Problem, cold, warm_factory, guess, label: str):
    """Warm start from ``guess`` (when given); on failure retry from the default guess.
    Returns (solution, attempts); ``cold()`` and ``warm_factory()`` give the solvers on demand."""
    attempts = []
    if guess is not None:
        sol = warm_factory().solve(problem, guess)
        attempts.append(attempt_record(label, sol))
        if sol.success:
            return sol, attempts
    sol = cold().solve(problem)
    attempts.append(attempt_record("default guess", sol))
    return sol, attempts


def write_checked_case(out, problem: Problem, sol, attempts: list) -> dict:
    """Forward re-check and the atomic case folder, with the primal-dual solution for warm starts."""
    from colloc_balance.output.results import write_case
    from colloc_balance.solver.ipopt import nlp_solution
    from colloc_balance.solver.whole_model import on_whole_model
    from colloc_balance.verify.checks import run_checks

    shown, nlp = on_whole_model(sol), nlp_solution(sol)  # checked and reported on the whole model
    return write_case(out, shown, run_checks(shown), problem.config_hash(), attempts,
                      extra_files={"solution.npz": {"w": nlp.w, "lam_g": nlp.lam_g, "lam_x": nlp.lam_x,
                                                    "nodes_s": nlp.ocp.nodes}})


def run_case(problem: Problem | str | Path, out_dir: str | Path, guess: Solution | None = None,
             print_level: int | None = None, log=print) -> tuple[Solution, dict]:
    """Solve ``problem``, re-check it by forward simulation and write ``out_dir/<case>/``
    (with ``solution.npz``, so a later sweep can resume from or warm-start on it)."""
    if not isinstance(problem, Problem):
        problem = load_problem(problem)
    out_dir = check_output_folder(out_dir, n_cases=1, n_points=problem.n_points)  # before a minute of solving
    remove_partial_folders(out_dir)
    ck = case_checkpoint(out_dir, problem, guess)
    if ck is not None and ck.discarded:
        log(f"removed the checkpoint of an earlier solve of {problem.case} with another configuration or start")
    sol = solve(problem, guess=guess, print_level=print_level, log=log, checkpoint=ck)
    start = "default guess" if guess is None else "warm from the given solution"
    summ = write_checked_case(out_dir, problem, sol, [{**attempt_record(start, sol), "chosen": True}])
    if ck is not None:
        ck.remove()
    log(format_summary(summ))
    log(f"wrote {Path(out_dir) / problem.case}/")
    return sol, summ


def case_checkpoint(out_dir: Path, problem: Problem, guess: Solution | None):
    """The mesh-loop checkpoint of one solve into ``out_dir`` (``out_dir/.checkpoints/<case>``), keyed by the
    configuration and the start (none, or the start's primal vector); None with mesh convergence off."""
    import hashlib

    if not problem.mesh.convergence.enabled:
        return None
    from colloc_balance.solver.ipopt import nlp_solution

    start = "default guess" if guess is None else \
        "guess " + hashlib.sha256(nlp_solution(guess).w.tobytes()).hexdigest()[:16]
    return keyed_checkpoint(out_dir, problem, f" start={start}")


def keyed_checkpoint(out_dir: str | Path, problem: Problem, how: str):
    """The mesh-loop checkpoint of ``problem`` solved into ``out_dir`` (``out_dir/.checkpoints/<case>``), keyed by
    its configuration hash followed by ``how`` (how the solve was started); the same problem's earlier hashes are
    accepted too."""
    from colloc_balance.solver.checkpoint import Checkpoint, checkpoint_folder
    from colloc_balance.solver.refinement_rules import resumable_without_vectors

    keys = [h + how for h in problem.known_hashes()]  # this hash first, then the problem's earlier ones
    return Checkpoint(checkpoint_folder(out_dir, problem.case), keys[0], tuple(keys[1:]),
                      vectors_optional=resumable_without_vectors(problem))


def read_case_files(folder: Path) -> tuple[dict, object]:
    """(summary.json as a dict, solution.npz as numpy's NpzFile) of a finished case folder; FileNotFoundError naming
    what is missing."""
    import json

    import numpy as np

    try:
        return json.loads((folder / "summary.json").read_text()), np.load(folder / "solution.npz")
    except FileNotFoundError as exc:
        raise FileNotFoundError(f"{folder}: not a finished case folder (no {Path(exc.filename).name}); give a "
                                "folder written by `colloc-balance solve` or `sweep`") from exc


def load_case(folder: str | Path) -> Solution:
    """The Solution written to a case folder (its problem file and overrides from summary.json, the
    primal-dual vectors and mesh from solution.npz), re-transcribed, for replays and comparisons: the NLP's own
    solution, a symmetric half's for a case solved on it (``solver.whole_model.on_whole_model`` reads it on the
    whole model). Raises
    ValueError when that problem no longer resolves to the configuration the case was solved with (its
    ``config_hash``): the vectors would be read as another NLP's."""
    from colloc_balance.solver.ipopt import solution_from_vectors
    from colloc_balance.transcription.ocp import build_ocp

    folder = Path(folder)
    summ, data = read_case_files(folder)
    problem = load_problem(summ["problem_file"], summ.get("overrides") or None)
    if problem.family:
        names = [problem.profile(i).case for i in range(len(problem.family))]
        problem = problem.profile(names.index(summ["case"]))
    then, now = summ.get("config_hash"), _hashes_of(problem, summ)
    if then and then not in now and problem.symmetry == "sagittal":  # solved on the whole model, before the half
        whole = load_problem(summ["problem_file"], {**(summ.get("overrides") or {}), "symmetry": "none"})
        if then in _hashes_of(whole, summ):
            problem, now = whole, _hashes_of(whole, summ)
    if then and then not in now:  # a folder from before the hash was written is read as it is
        raise ValueError(f"{folder}: its problem ({summ['problem_file']}, with its overrides) is not the one it was "
                         f"solved with any more (configuration {then} then, {now[0]} now): the file, a file it extends or "
                         "the model changed since; solve the case again, or restore the files it was solved with")
    if "nodes_s" in data.files:
        problem = problem.with_nodes(data["nodes_s"])
    ocp = build_ocp(problem)
    return solution_from_vectors(ocp, problem, data["w"], data["lam_g"], data["lam_x"], summ["solver"]["status"])


def _hashes_of(problem: Problem, summ: dict) -> list[str]:
    """The configuration hashes ``problem`` may have been solved under: as its file says, and on the first mesh the
    case's summary records (``--intervals`` changes the mesh without an override)."""
    mesh = summ.get("mesh") or {}
    first = (mesh.get("history") or [{}])[0].get("intervals", mesh.get("intervals"))
    out = problem.known_hashes()
    if isinstance(first, int) and first >= 3 and first != problem.mesh.intervals:
        out += problem.with_intervals(first).known_hashes()
    return out


def start_from_case(problem: Problem, folder: str | Path) -> Solution:
    """A finished case folder as the start of ``problem`` (another weighting, or the same problem once more): its
    solution, checked to be a start of this problem's NLP on that case's mesh. With ``mesh.convergence`` on, the loop
    starts on that mesh; with it off the case must have been solved on this problem's own mesh. Raises ValueError
    saying which differs."""
    import numpy as np

    from colloc_balance.solver.refinement import own_nodes
    from colloc_balance.transcription.ocp import build_ocp

    sol = load_case(folder)
    nodes = sol.ocp.nodes
    if not problem.mesh.convergence.enabled and not np.array_equal(nodes, own_nodes(problem)):
        raise ValueError(f"--start-from {folder}: that case was solved on {len(nodes) - 1} intervals and this problem "
                         f"({problem.file}, mesh.convergence off) is solved on its own {len(own_nodes(problem)) - 1}; "
                         "give a case solved on the same mesh, or turn mesh.convergence on (the loop then starts on "
                         "that case's mesh)")
    if not sol.ocp.problem.same_nlp_as(problem.with_nodes(nodes)):
        n_own = build_ocp(problem.with_nodes(nodes)).w0.size
        if n_own != sol.w.size:
            raise ValueError(f"--start-from {folder}: that case's NLP has {sol.w.size} variables and this problem's on "
                             f"the same mesh has {n_own}: it was solved with another model, control or options; give "
                             "a case of this problem (the weights may differ)")
    return sol


END_KEYS = ("com_cm", "com_vel_cm_s", "trunk_deg", "max_joint_speed_deg_s")


def robustness_line(r: dict) -> str:
    """One replay of ``verify.robustness`` in words: its outcome, why, and its peaks and margin."""
    head = f"{r['replay']:<10} {r['profile']:<16} "
    if "skipped" in r:
        return head + f"skipped: {r['skipped']}"
    if "peaks" not in r:
        return head + "falls: the replay failed at its first step"
    mos, e, p = r["margin_of_stability"], r["end"], r["peaks"]
    if r["outcome"] == "stands":
        why = "stands (meets the end criteria)"
    elif r["outcome"] == "falls":
        why = (f"falls: the replay stopped at {r['stopped_s']:.2f} s" if not r["completed"] else
               f"falls: the extrapolated CoM left the base of support at {mos['left_support_s']:.2f} s")
    else:
        why = "does not settle (over the feet, not at rest)"
    if not r["standing"] and r["completed"]:
        why += (f"; at the end CoM {e['com_cm']:.2f} cm, {e['com_vel_cm_s']:.2f} cm/s, trunk {e['trunk_deg']:.2f} deg,"
                f" joints {e['max_joint_speed_deg_s']:.1f} deg/s (over: {','.join(r['failed'])})")
    return head + why + (f"; peaks CoM {p['com_cm']:.2f} cm, trunk {p['trunk_deg']:.2f}, hip {p['hip_flexion_deg']:.2f}"
                         f" deg; least margin of stability {mos['min_margin_cm']:.2f} cm at {mos['min_margin_time_s']:.2f} s")


def write_robustness(folder: str | Path, variation: float | None = 0.2, log=print,
                     profiles: list[tuple[str, dict]] = (), out_dir: str | Path | None = None) -> list[dict]:
    """``robustness.json`` and ``robustness.csv`` in a case folder (or in ``out_dir``/<folder name>): its optimum
    replayed on profiles it was not optimised for (``verify.robustness``): peaks -/+ ``variation`` (None: none of
    those) and ``profiles``, (source text, perturbation keys) pairs each read onto the case's own perturbation
    (``profile_of``)."""
    import csv
    import json

    from colloc_balance.problem.platform_keys import profile_of
    from colloc_balance.solver.whole_model import on_whole_model
    from colloc_balance.verify.robustness import robustness

    sol = on_whole_model(load_case(Path(folder)))  # replayed on the whole model, as the case was checked
    own = [profile_of(sol.problem, keys, source) for source, keys in profiles]
    rows = robustness(sol, variation, profiles=[p for p, _ in own])
    folder = Path(folder) if out_dir is None else Path(out_dir) / Path(folder).resolve().name
    folder.mkdir(parents=True, exist_ok=True)
    (folder / "robustness.json").write_text(json.dumps({"case": sol.problem.case, "variation": variation,
                                                        "profiles": [spec for _, spec in own],
                                                        "replays": rows}, indent=2, default=float) + "\n")
    from colloc_balance.transcription.outcomes import PEAK_KEYS

    keys = list(PEAK_KEYS)
    with (folder / "robustness.csv").open("w", newline="") as fh:
        w = csv.writer(fh)
        w.writerow(["replay", "profile", "outcome", "completed", "standing", "failed", "stopped_s",
                    "min_margin_of_stability_cm", "min_margin_time_s", "left_support_s",
                    *[f"end_{k}" for k in END_KEYS], *[f"peak_{k}" for k in keys]])
        for r in rows:
            pk, end, mos = r.get("peaks") or {}, r.get("end") or {}, r.get("margin_of_stability") or {}
            w.writerow([r["replay"], r["profile"], r.get("outcome", "skipped" if "skipped" in r else ""),
                        r.get("completed"), r.get("standing"), ";".join(r.get("failed", [])) or r.get("skipped", ""),
                        r.get("stopped_s"), mos.get("min_margin_cm"), mos.get("min_margin_time_s"),
                        mos.get("left_support_s"), *[end.get(k) for k in END_KEYS], *[pk.get(k) for k in keys]])
    for r in rows:
        log("  " + robustness_line(r))
    log(f"wrote {folder / 'robustness.json'}")
    return rows
