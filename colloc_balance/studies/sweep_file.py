"""Sweep files: the cases of a sweep and the case whose solution warm-starts each, read and checked.

    format: colloc_balance.sweep/1
    cases:
      - {problem: set1_com.yaml}
      - {problem: set2_cond1.yaml, warm_start: set1_com}
"""
from __future__ import annotations

from dataclasses import dataclass
from pathlib import Path

from colloc_balance.problem.problem_file import load_problem
from colloc_balance.problem.sections import ProblemFileError
from colloc_balance.reader import read_yaml_mapping
from colloc_balance.problem.problem import Problem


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


def select_cases(cases: list[SweepCase], only: list[str] | None, log=print,
                 warm_starts: bool = True, asked_by: str = "cases", sweep_name: str = "") -> list[SweepCase]:
    """The cases named in ``only`` and, with ``warm_starts``, every case their warm starts depend on (so the
    continuation is the sweep file's); all cases when ``only`` is None. ``asked_by`` (where the names came from)
    and ``sweep_name`` are for the error that names an unknown one."""
    if only is None:
        return cases
    by_name = {c.problem.case: c for c in cases}
    unknown = [n for n in only if n not in by_name]
    if unknown:
        where = f"the sweep file {sweep_name}" if sweep_name else "the sweep file"
        raise ValueError(f"{asked_by}: {', '.join(unknown)}: not in {where} (its cases: {', '.join(by_name)})")
    keep = set()
    for name in only:
        while name is not None and name not in keep:
            keep.add(name)
            name = by_name[name].warm_start if warm_starts else None
    extra = sorted(keep - set(only))
    if extra:
        log(f"also solving {', '.join(extra)}: the listed cases are warm-started from them")
    return [c for c in cases if c.problem.case in keep]
