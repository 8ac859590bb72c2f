"""A family of platform profiles with one shared feedback law, end to end: solve them together
(``solver.family``), replay the policy on every profile, write ``OUT/<case>/`` with one case folder
per profile, ``family.json`` (the shared gains, every profile's verdicts and peaks) and ``family.csv``."""
from __future__ import annotations

import csv
import json
from pathlib import Path

import numpy as np

from colloc_balance.output.folders import check_output_folder, remove_partial_folders
from colloc_balance.problem.problem_file import Problem
from colloc_balance.solver.family import solve_family
from colloc_balance.studies.case import attempt_record, write_checked_case


def law_of_case(problem: Problem, folder: str | Path) -> np.ndarray:
    """The optimised law's gains of a finished feedback case folder, checked to be a law of ``problem``'s kind (the
    same control block: signals, gain signals, rectification, standing law, delay); raises ValueError saying
    which differs."""
    from colloc_balance.studies.case import load_case

    sol = load_case(folder)
    mine, theirs = problem.profile(0).resolved.get("control"), sol.problem.resolved.get("control")
    if sol.ocp.feedback is None or mine != theirs:
        raise ValueError(f"--start-from {folder}: that case's control block ({theirs}) is not this family's "
                         f"({mine}); give a case solved with the same feedback law")
    lay = sol.ocp.layout
    return np.asarray(sol.w, float)[lay.size - lay.n_gains:]


def run_family(problem: Problem, out_dir: str | Path, print_level: int | None = None, log=print,
               law_gains: np.ndarray | None = None) -> dict:
    """Solve, check and write a family; returns the family summary (``family.json``). ``law_gains``: a law
    (``law_of_case``) every profile starts on, replayed under its own profile; None: ``control.start``."""
    from colloc_balance.output.feedback import control_summary
    from colloc_balance.output.results import format_summary

    folder = check_output_folder(Path(out_dir) / problem.case, n_cases=len(problem.family),
                                 n_points=problem.n_points)
    remove_partial_folders(folder)
    sols = solve_family(problem, print_level=print_level, log=log, law_gains=law_gains)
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
