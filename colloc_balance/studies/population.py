"""``colloc-balance population FILE``: every subject x case, resumable, and the spread of the peaks.

A population file lists subjects as override sets on top of a sweep file's cases:

    format: colloc_balance.population/1
    sweep: table2.yaml            # relative to this file
    cases: [set1_com, set1_trunk] # optional: a subset (their warm-start sources are solved too)
    subjects:
      - {name: weaker, set: {model_overrides.strength_scale: 0.7}}
      - {name: slower, set: {delay.duration_s: 0.15}}

Each subject is a sweep into ``OUT/<subject>/`` (same continuation, same resume rule: a finished
case of the same configuration is not solved again). Then ``OUT/population.csv`` gives, per case
and peak, every subject's value with the mean, standard deviation, least and largest, and
``OUT/report/`` the subjects side by side (``report.make_variants_report``).
"""
from __future__ import annotations

import csv
import re
from dataclasses import dataclass
from pathlib import Path

import numpy as np
from colloc_balance.output.html import write_study_page
from colloc_balance.problem.sections import ProblemFileError
from colloc_balance.reader import read_yaml_mapping
from colloc_balance.transcription.outcomes import PEAK_KEYS

FORMAT_ID = "colloc_balance.population/1"
PEAKS = PEAK_KEYS


@dataclass(frozen=True)
class Subject:
    name: str
    overrides: dict


@dataclass(frozen=True)
class Population:
    file: Path
    sweep: Path
    cases: list[str] | None
    subjects: list[Subject]


def load_population(path: str | Path) -> Population:
    """Read and check a population file (each error names the file and the key); every subject's
    overrides are validated on the sweep's first case before anything is solved."""
    from colloc_balance.problem.problem_file import load_problem
    from colloc_balance.studies.sweep_file import load_sweep

    path = Path(path)
    doc = read_yaml_mapping(path, "population YAML file", ProblemFileError, FORMAT_ID)
    unknown = set(doc) - {"format", "sweep", "cases", "subjects", "description"}
    if unknown:
        raise ProblemFileError(path, sorted(unknown)[0], doc[sorted(unknown)[0]],
                               "only format, sweep, cases, subjects, description")
    if not isinstance(doc.get("sweep"), str) or not (path.parent / doc["sweep"]).is_file():
        raise ProblemFileError(path, "sweep", doc.get("sweep"), "the path of an existing sweep file, relative to this file")
    sweep = (path.parent / doc["sweep"]).resolve()
    cases = doc.get("cases")
    if cases is not None and not (isinstance(cases, list) and cases and all(isinstance(c, str) for c in cases)):
        raise ProblemFileError(path, "cases", cases, "a list of case names of the sweep file")
    raw = doc.get("subjects")
    if not isinstance(raw, list) or not raw:
        raise ProblemFileError(path, "subjects", raw, "a non-empty list of {name: NAME, set: {dotted.key: value}}")
    subjects: list[Subject] = []
    for i, s in enumerate(raw):
        if not isinstance(s, dict) or set(s) - {"name", "set", "description"}:
            raise ProblemFileError(path, f"subjects[{i}]", s, "{name: NAME, set: {dotted.key: value, ...}}")
        name = s.get("name")
        if not isinstance(name, str) or not re.fullmatch(r"[A-Za-z0-9_.-]+", name) or name in ("report",):
            raise ProblemFileError(path, f"subjects[{i}].name", name, "a folder-safe name (letters, digits, _ . -)")
        if name in [x.name for x in subjects]:
            raise ProblemFileError(path, f"subjects[{i}].name", name, "a name no other subject has")
        over = s.get("set", {}) or {}
        if not isinstance(over, dict):
            raise ProblemFileError(path, f"subjects[{i}].set", over, "a mapping dotted.key: value")
        subjects.append(Subject(name, dict(over)))
    first = load_sweep(sweep)[0].problem
    for i, s in enumerate(subjects):
        try:
            load_problem(first.file, s.overrides)
        except (ProblemFileError, ValueError) as exc:
            raise ProblemFileError(path, f"subjects[{i}].set", s.overrides, f"overrides valid on every case; {exc}") from exc
    return Population(path, sweep, cases, subjects)


def run_population(path: str | Path, out: str | Path, workers: int = 1, intervals: int | None = None,
                   backend: str = "local", scheduler=None, log=print,
                   overrides: dict | None = None, print_level: int = 0) -> dict[str, list[dict]]:
    """Every subject's sweep, then population.csv and the side-by-side report. ``overrides``: dotted problem keys
    set on every case of every subject (a key a subject sets itself is refused: the subjects are the study).
    ``print_level``: Ipopt's, for every solve."""
    from colloc_balance.output.report import make_variants_report
    from colloc_balance.studies.sweep import run_sweep

    pop = load_population(path)
    overrides = dict(overrides or {})
    for s in pop.subjects:
        clash = sorted(set(overrides) & set(s.overrides))
        if clash:
            raise ValueError(f"{path}: subject {s.name} sets {clash[0]} itself; drop --set {clash[0]}=... or change "
                             "the subject in the population file")
    out = Path(out)
    results: dict[str, list[dict]] = {}
    for k, s in enumerate(pop.subjects):
        log(f"subject {k + 1}/{len(pop.subjects)}: {s.name} "
            + (", ".join(f"{a}={b}" for a, b in s.overrides.items()) or "(the problem files as they are)"))
        results[s.name] = run_sweep(pop.sweep, out / s.name, workers=workers, intervals=intervals, backend=backend,
                                    scheduler=scheduler, log=log, overrides={**overrides, **s.overrides},
                                    only=pop.cases, print_level=print_level,
                                    only_named_by=f"{pop.file}: cases")
    csv_path = write_population_csv(out / "population.csv", pop, results)
    log(f"wrote {csv_path}")
    # the page and the side-by-side report show what this population's configurations gave: a subject whose
    # every case crashed has nothing to show, and a summary another configuration left is not shown
    solved = {s.name: sorted(r["case"] for r in results[s.name] if "peaks" in r) for s in pop.subjects}
    shown = [s for s in pop.subjects if solved[s.name]]
    figures = make_variants_report([out / s.name for s in shown], out / "report", log=log) if shown else []
    cases = {f"{s.name}/{c}": out / s.name / c for s in shown for c in solved[s.name]}
    page = write_study_page(out, f"Population {Path(path).name}", cases=cases, figures=figures)
    log(f"wrote {page}")
    return results


def write_population_csv(path: Path, pop: Population, results: dict[str, list[dict]]) -> Path:
    """One row per case and peak: each subject's value, mean, std, min, max (NaN where unsolved)."""
    names = [s.name for s in pop.subjects]
    by = {n: {s["case"]: s for s in results.get(n, [])} for n in names}
    cases: list[str] = []
    for n in names:
        cases += [c for c in by[n] if c not in cases]
    with path.open("w", newline="") as fh:
        w = csv.writer(fh)
        w.writerow(["case", "peak"] + names + ["mean", "std", "min", "max", "subjects_solved"])
        for c in cases:
            for peak in PEAKS:
                vals = [by[n][c]["peaks"][peak] if c in by[n] and by[n][c]["solver"]["success"] else np.nan
                        for n in names]
                v = np.array(vals, float)
                ok = v[np.isfinite(v)]
                stats = [ok.mean(), ok.std(), ok.min(), ok.max()] if len(ok) else [np.nan] * 4
                w.writerow([c, peak] + [f"{x:.6g}" for x in vals] + [f"{x:.6g}" for x in stats] + [len(ok)])
    return path
