"""Continuation along one cost weight (``colloc-balance continue``): the sensitivity walk of ``weights.<W>``
(``studies.sensitivity``) without the local derivatives. One built NLP for the whole path, each point
warm-started from its neighbour towards the problem's own value, which is solved first (with mesh convergence
on, its converged mesh carries the walk); finished points are kept when the walk is run again, and
``sensitivity.csv`` and ``sensitivity.png`` tabulate it."""
from __future__ import annotations

import json
from pathlib import Path

from colloc_balance.problem.problem_file import load_problem


def run_continuation(problem_file: str | Path, param: str, values: list[float], out: str | Path,
                     overrides: dict | None = None, intervals: int | None = None, log=print,
                     print_level: int = 0) -> list[dict]:
    """Walk the cost weight ``param`` (k_x, k_theta or k_mu) of ``problem_file`` through ``values`` (and the
    problem's own value); writes ``OUT/<case>_<param>_<value>/`` per point and returns their summaries in the
    order of the values. ``print_level``: Ipopt's, for every solve."""
    from colloc_balance.studies.sensitivity import run_sensitivity

    problem = load_problem(problem_file, overrides)
    if param not in problem.weights:
        raise ValueError(f"--param {param!r}: expected one of {sorted(problem.weights)}")
    negative = [v for v in values if v < 0]
    if negative:
        raise ValueError(f"--values: found {negative[0]:g}; a cost weight is >= 0")
    rows = run_sensitivity(problem_file, f"weights.{param}", values, out, overrides=overrides, intervals=intervals,
                           local=False, log=log, print_level=print_level, tag=param)
    return [json.loads((Path(out) / r["case"] / "summary.json").read_text()) for r in rows]
