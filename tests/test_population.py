"""Whole-table variants (sweep --set), the side-by-side report, and populations."""
from __future__ import annotations

import csv
import json
import subprocess
import sys
from pathlib import Path

import pytest

from colloc_balance.studies.population import load_population
from colloc_balance.problem.sections import ProblemFileError
from test_cli_hardening import _mini_sweep  # a sweep file naming shipped problems

PROBLEMS = Path(__file__).resolve().parent.parent / "problems"
INTERVALS = "10"  # 0.15 s intervals: ~3 s a solve; variants and populations are under test, not the answers


def _cli(*args) -> subprocess.CompletedProcess:
    return subprocess.run([sys.executable, "-m", "colloc_balance.cli", *args], capture_output=True, text=True)


def test_example_population_loads():
    pop = load_population(PROBLEMS / "population_example.yaml")
    assert [s.name for s in pop.subjects] == ["strength_minus_30pct", "delay_150ms", "mass_plus_20pct"]
    assert pop.sweep.name == "table2.yaml" and pop.cases is None


@pytest.mark.parametrize("body, key", [
    ("subjects: []", "subjects"),
    ("subjects: [{name: a, set: {weights.k_thta: 1}}]", "subjects[0].set"),
    ("subjects: [{name: a}, {name: a}]", "subjects[1].name"),
    ("subjects: [{name: 'a/b'}]", "subjects[0].name"),
    ("subjects: [{name: a}]\ncolour: red", "colour"),
])
def test_bad_population_files_name_the_key(tmp_path, body, key):
    f = tmp_path / "pop.yaml"
    f.write_text(f"format: colloc_balance.population/1\nsweep: {PROBLEMS / 'table2.yaml'}\n{body}\n")
    with pytest.raises(ProblemFileError) as exc:
        load_population(f)
    assert exc.value.key == key and str(f) in str(exc.value)


def test_selected_cases_bring_their_warm_start_sources():
    from colloc_balance.studies.sweep_file import load_sweep, select_cases

    cases = select_cases(load_sweep(PROBLEMS / "table2.yaml"), ["set3_low_cond2"], log=lambda *a: None)
    assert [c.problem.case for c in cases] == ["set1_com", "set2_cond1", "set2_cond2", "set3_low_cond2"]
    with pytest.raises(ValueError, match="not in the sweep file"):
        select_cases(load_sweep(PROBLEMS / "table2.yaml"), ["set9"], log=lambda *a: None)


def test_selected_cases_with_cold_starts_come_alone():
    """``sweep --cases`` with cold starts on the cases' own meshes: no case needs another, so none is added."""
    from colloc_balance.studies.sweep_file import load_sweep, select_cases

    cases = select_cases(load_sweep(PROBLEMS / "3d" / "table2.yaml"), ["set3_high_cond2", "set1_trunk"],
                         log=lambda *a: None, warm_starts=False)
    assert [c.problem.case for c in cases] == ["set1_trunk", "set3_high_cond2"]  # the file's order


def test_an_unknown_case_on_the_command_line_is_named_with_the_sweep_file(tmp_path, capsys):
    from colloc_balance.cli import main

    assert main(["sweep", str(PROBLEMS / "table2.yaml"), "--cases", "set1_com,set9", "--out", str(tmp_path / "o"),
                 "--starts", "cold"]) == 2
    err = capsys.readouterr().err
    assert "--cases: set9: not in the sweep file table2.yaml" in err and not (tmp_path / "o").exists()
    with pytest.raises(SystemExit) as exc:
        main(["sweep", str(PROBLEMS / "table2.yaml"), "--cases", ","])
    assert exc.value.code == 2 and "expected case names" in capsys.readouterr().err


@pytest.mark.slow(seconds=100)
def test_variants_and_population_run_and_report(tmp_path):
    # set2_cond7 alone (a Set 2 case, so the variants' peak plot has a point): variants and populations are under
    # test here, not the walk between cases (test_sweep.py)
    sweep = _mini_sweep(tmp_path, "set2_cond7")
    pop = tmp_path / "pop.yaml"
    pop.write_text(f"format: colloc_balance.population/1\nsweep: {sweep}\ncases: [set2_cond7]\nsubjects:\n"
                   "  - {name: ref, set: {mesh.convergence.enabled: false}}\n"
                   "  - {name: slow, set: {delay.duration_s: 0.12, mesh.convergence.enabled: false}}\n")
    r = _cli("population", str(pop), "--out", str(tmp_path / "popout"), "--intervals", INTERVALS)
    assert r.returncode == 0, r.stdout + r.stderr
    prow = [x for x in csv.DictReader((tmp_path / "popout" / "population.csv").open()) if x["peak"] == "com_cm"]
    assert len(prow) == 1 and prow[0]["subjects_solved"] == "2"
    own = {name: json.loads((tmp_path / "popout" / name / "set2_cond7" / "summary.json").read_text())["peaks"]["com_cm"]
           for name in ("ref", "slow")}
    # each subject's column is its own case's peak; the statistics are theirs (the CSV keeps 6 significant digits)
    assert {name: float(prow[0][name]) for name in own} == pytest.approx(own, rel=1e-5)
    assert own["ref"] != pytest.approx(own["slow"], rel=1e-4)  # a longer delay moves the CoM peak
    assert float(prow[0]["mean"]) == pytest.approx(sum(own.values()) / 2, rel=1e-5)
    assert (float(prow[0]["min"]), float(prow[0]["max"])) == pytest.approx((min(own.values()), max(own.values())),
                                                                             rel=1e-5)
    assert (tmp_path / "popout" / "report" / "variants.md").is_file()

    # a variant: the same sweep with a model override, compared with the reference subject's folder (a sweep's
    # folder like any other: the population ran the sweep into it)
    base, weak = tmp_path / "popout" / "ref", tmp_path / "weak"
    r = _cli("sweep", str(sweep), "--out", str(weak), "--intervals", INTERVALS, "--starts", "cold",
             "--set", "model_overrides.strength_scale=0.8", "--set", "mesh.convergence.enabled=false")
    assert r.returncode == 0, r.stdout + r.stderr
    rows = {x["case"]: x for x in csv.DictReader((weak / "sweep.csv").open())}
    assert rows["set2_cond7"]["overrides.model_overrides.strength_scale"] == "0.8"
    # resumable: the same override again solves nothing
    r = _cli("sweep", str(sweep), "--out", str(weak), "--intervals", INTERVALS, "--starts", "cold",
             "--set", "model_overrides.strength_scale=0.8", "--set", "mesh.convergence.enabled=false")
    assert "resuming: 1 case(s)" in r.stdout
    r = _cli("report", str(base), str(weak), "--out", str(tmp_path / "cmp"))
    assert r.returncode == 0, r.stdout + r.stderr
    table = (tmp_path / "cmp" / "variants.md").read_text()
    assert "weak (" in table and "model_overrides.strength_scale=0.8" in table and table.count("| set2_cond7 |") == 2
    assert (tmp_path / "cmp" / "variants_peaks.png").is_file()
    from conftest import assert_page_resolves

    page = assert_page_resolves(tmp_path / "popout" / "index.html")
    assert page.count("/set2_cond7/index.html") == 2  # both subjects' case pages
    assert_page_resolves(tmp_path / "cmp" / "index.html")


def test_a_set_flag_on_a_key_a_subject_sets_itself_is_refused_before_any_solve(tmp_path):
    from colloc_balance.studies.population import run_population

    with pytest.raises(ValueError, match="subject delay_150ms sets delay.duration_s itself"):
        run_population(PROBLEMS / "population_example.yaml", tmp_path / "out",
                       overrides={"delay.duration_s": 0.12}, log=lambda *a: None)
    assert not (tmp_path / "out").exists()
