"""A family of platform profiles with one shared feedback law, end to end: solve them together
(``solver.family_nlp``), replay the policy on every profile, write ``OUT/<case>/`` with one case folder
per profile, ``family.json`` (the shared gains, every profile's verdicts and peaks) and ``family.csv``; and,
to start from, every profile solved alone (``solve_profiles_alone``)."""
from __future__ import annotations

import csv
import json
from pathlib import Path

import numpy as np

from colloc_balance.output.folders import check_output_folder, remove_partial_folders
from colloc_balance.problem.problem import Problem
from colloc_balance.solver.family_nlp import solve_family
from colloc_balance.studies.case import attempt_record, read_case_files, write_checked_case


def law_of_case(problem: Problem, folder: str | Path) -> np.ndarray:
    """The optimised law's gains of a finished feedback case folder, checked to be a law of ``problem``'s kind (the
    same control block: signals, gain signals, rectification, standing law, delay); raises ValueError saying
    which differs."""
    from colloc_balance.studies.case import load_case

    sol = load_case(folder)
    from colloc_balance.problem.identity import plain

    mine, theirs = plain(problem.control), plain(sol.problem.control)
    if sol.ocp.feedback is None or mine != theirs:
        differ = {k: (theirs[k], mine[k]) for k in mine if mine[k] != theirs[k]}
        raise ValueError(f"--start-from {folder}: that case's control block is not this family's (that case's and "
                         f"this family's {differ}); give a case solved with the same feedback law")
    lay = sol.ocp.layout
    return np.asarray(sol.w, float)[lay.size - lay.n_gains:]


def member_folders(problem: Problem, folders: list[str | Path]) -> list[dict]:
    """Every profile's own finished case folder (one per profile of ``problem``'s family, in its order) read for
    ``solver.family_nlp.member_starts``: its summary and its primal-dual vectors and mesh. Raises ValueError naming a
    folder whose case is not its profile's problem (case and configuration hash)."""
    if len(folders) != len(problem.family):
        raise ValueError(f"{problem.file}: {len(folders)} case folders for a family of {len(problem.family)} profiles: "
                         "give one folder (its law starts every profile) or one per profile, in the file's order")
    out = []
    for i, f in enumerate(map(Path, folders)):
        summ, data = read_case_files(f)
        p = problem.profile(i)
        if summ.get("case") != p.case or summ.get("config_hash") not in p.known_hashes():
            raise ValueError(f"{f}: case {summ.get('case')!r} (configuration {summ.get('config_hash')}) is not "
                             f"profile {i + 1} of the family, {p.case!r} (configuration {p.config_hash()}); solve "
                             "that profile alone (a problem file extending the family's own case file, with the "
                             "profile's perturbation keys and case name) and give the folders in the family's order")
        out.append({"folder": str(f), "summary": summ, "w": data["w"], "lam_g": data["lam_g"],
                    "lam_x": data["lam_x"], "nodes_s": data["nodes_s"] if "nodes_s" in data.files else None})
    return out


#: where a family with ``family_start: alone`` writes every profile solved alone: ``OUT/<family case>/alone/<case>_<name>/``
ALONE_FOLDER = "alone"


def solve_profiles_alone(problem: Problem, out_dir: str | Path, print_level: int | None = None,
                         log=print) -> list[Path]:
    """Every profile of ``problem``'s family solved alone under the family's law, as its own case
    (``problem.profile``), into ``OUT/<family case>/alone/``; a folder that already holds that profile's finished
    solve of the same configuration is kept, not solved again. Returns the folders in the family's order, for
    ``member_folders``."""
    from colloc_balance.studies.case import run_case
    from colloc_balance.studies.sweep import is_done

    alone = Path(out_dir) / problem.case / ALONE_FOLDER
    folders = []
    for i in range(len(problem.family)):
        p = problem.profile(i)
        if is_done(alone, p):
            log(f"{p.case}: kept its earlier solve alone ({alone / p.case})")
        else:
            log(f"{p.case}: solving profile {i + 1} of {len(problem.family)} alone first")
            sol, _ = run_case(p, alone, print_level=print_level, log=log)
            if not sol.success:
                log(f"{p.case}: alone it ended {sol.status}; the family starts from that last iterate")
        folders.append(alone / p.case)
    return folders


def run_family(problem: Problem, out_dir: str | Path, print_level: int | None = None, log=print,
               law_gains: np.ndarray | None = None, members: list[dict] | None = None) -> dict:
    """Solve, check and write a family; returns the family summary (``family.json``). ``law_gains``: a law
    (``law_of_case``) every profile starts on, replayed under its own profile; ``members``: every profile's own
    optimum (``member_folders``), the shared gains fitted to all of them; neither: ``control.start``."""
    from colloc_balance.output.feedback_figures import control_summary
    from colloc_balance.output.terminal import format_summary

    folder = check_output_folder(Path(out_dir) / problem.case, n_cases=len(problem.family),
                                 n_points=problem.n_points)
    remove_partial_folders(folder)
    sols = solve_family(problem, print_level=print_level, log=log, law_gains=law_gains, members=members)
    rows = []
    for sol in sols:
        summ = write_checked_case(folder, sol.problem, sol, [{**attempt_record("default guess (family)", sol),
                                                             "chosen": True}])
        log(format_summary(summ))
        a = summ["acceptance"]
        rows.append({"profile": sol.problem.case, "perturbation": sol.problem.perturbation_spec,
                     "objective": sol.objective, "peaks": summ["peaks"],
                     "collocation_accepted": a["collocation"]["accepted"], "forward_accepted": a["forward"]["accepted"],
                     "forward_failed": a["forward"]["failed"], "max_joint_gap_deg": a["forward"]["max_joint_gap_deg"]})
    gains = [np.asarray(s.ocp.layout.gains(s.w)) for s in sols]
    family = {"case": problem.case, "profiles": rows, "status": sols[0].status, "success": bool(sols[0].success),
              "iterations": sols[0].iterations, "wall_time_s": sols[0].wall_time_s,
              "objective_sum": float(sum(s.objective for s in sols)),
              "shared_gains_identical": bool(all(np.array_equal(gains[0], g) for g in gains)),
              "control": control_summary(sols[0])}
    (folder / "family.json").write_text(json.dumps(family, indent=2, default=float) + "\n")
    with (folder / "family.csv").open("w", newline="") as fh:
        w = csv.writer(fh)
        keys = list(rows[0]["peaks"])
        w.writerow(["profile", "objective", *keys, "collocation_accepted", "forward_accepted", "max_joint_gap_deg"])
        for r in rows:
            w.writerow([r["profile"], r["objective"], *[r["peaks"][k] for k in keys], r["collocation_accepted"],
                        r["forward_accepted"], r["max_joint_gap_deg"]])
    log(f"wrote {folder}/ ({len(rows)} profiles, one law)")
    return family
