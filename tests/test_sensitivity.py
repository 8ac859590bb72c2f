"""Sensitivity walks, model overrides, dotted-key overrides and exact local sensitivities."""
from __future__ import annotations

import csv
import json
import subprocess
import sys
from dataclasses import replace
from pathlib import Path

import numpy as np
import pytest

from colloc_balance.model.overrides import OverrideError, apply_overrides, validate_overrides
from colloc_balance.problem.problem_file import load_problem, read_raw
from colloc_balance.problem.sections import ProblemFileError
from colloc_balance.problem.dotted import parse_assignment, set_dotted
from colloc_balance.studies.sensitivity import default_value, parse_values, plan

PROBLEMS = Path(__file__).resolve().parent.parent / "problems"
FIXED_MESH = {"mesh.convergence.enabled": False}  # one mesh: mesh convergence has its own tests (test_refinement.py)
INTERVALS = 20
COMMAND_INTERVALS = "10"  # the command test: ~3 s a solve; the command is under test, not the derivatives


def test_parse_values_and_ranges():
    assert parse_values("1,2.5,1e3", None) == [1.0, 2.5, 1000.0]
    assert parse_values(None, "0:1:3") == [0.0, 0.5, 1.0]
    v = parse_values(None, "1000:300000:8:log")
    assert len(v) == 8 and v[0] == pytest.approx(1000) and v[-1] == pytest.approx(300000)
    assert np.allclose(np.diff(np.log(v)), np.log(300) / 7)
    for bad in (("1,x", None), (None, "1:2"), (None, "0:10:4:log"), (None, "1:2:1"), ("1", "1:2:3"), (None, None)):
        with pytest.raises(ValueError):
            parse_values(*bad)


def test_assignments_and_dotted_keys():
    assert parse_assignment("effort_scale=81000") == ("effort_scale", 81000)
    assert parse_assignment("model_overrides.strength_scale_of={soleus: 0.5}")[1] == {"soleus": 0.5}
    with pytest.raises(ValueError, match="KEY=VALUE"):
        parse_assignment("effort_scale")
    doc = {"bounds": {"activation": [0.01, 1.0]}}
    assert set_dotted(doc, "bounds.activation.1", 0.8)["bounds"]["activation"] == [0.01, 0.8]
    assert doc["bounds"]["activation"] == [0.01, 1.0]  # a copy
    with pytest.raises(ValueError, match="index it with 0..1"):
        set_dotted(doc, "bounds.activation.2", 0.8)
    # a misspelt key is named by the problem's own validation, with the file
    with pytest.raises(ProblemFileError, match="weights.k_thta"):
        load_problem(PROBLEMS / "set1_com.yaml", {"weights.k_thta": 1})
    p = load_problem(PROBLEMS / "set1_com.yaml", {"delay.duration_s": 0.12, "bounds.activation.1": 0.9})
    assert p.delay.duration_s == 0.12 and p.bounds.activation == (0.01, 0.9)
    assert p.overrides == {"delay.duration_s": 0.12, "bounds.activation.1": 0.9}
    assert p.config_hash() != load_problem(PROBLEMS / "set1_com.yaml").config_hash()


def test_model_overrides(model):
    over = validate_overrides({"strength_scale": 0.7, "strength_scale_of": {"soleus": 0.5, "*_gas": 2},
                               "body_mass_scale": 1.2, "activation_time_constant_s": 0.02,
                               "cop_toe_limit_m": model.contact.toe_x_m - 0.01}, model)
    m2 = apply_overrides(model, over)
    f = {m.name: m.max_isometric_force_N for m in model.muscles}
    f2 = {m.name: m.max_isometric_force_N for m in m2.muscles}
    assert f2["soleus"] == pytest.approx(f["soleus"] * 0.35)
    assert f2["med_gas"] == pytest.approx(f["med_gas"] * 1.4)
    assert f2["tib_ant"] == pytest.approx(f["tib_ant"] * 0.7)
    assert m2.total_mass_kg == pytest.approx(model.total_mass_kg * 1.2)
    assert m2.muscle_model.activation_time_constant_s == 0.02
    assert m2.contact.toe_x_m == pytest.approx(model.contact.toe_x_m - 0.01)
    assert model.muscles[0].max_isometric_force_N == f[model.muscles[0].name]  # unchanged
    for bad, key in (({"strength_scale": -1}, "strength_scale"), ({"nope": 1}, "nope"),
                     ({"strength_scale_of": {"no_such_muscle": 1}}, "strength_scale_of.no_such_muscle"),
                     ({"cop_toe_limit_m": model.contact.heel_x_m - 0.1}, "cop_toe_limit_m")):
        with pytest.raises(OverrideError) as exc:
            validate_overrides(bad, model)
        assert exc.value.key == key
    with pytest.raises(ProblemFileError, match="model_overrides.strength_scale"):
        load_problem(PROBLEMS / "set1_com.yaml", {"model_overrides.strength_scale": 0})


def test_build_uses_the_overridden_model():
    from colloc_balance.transcription.ocp import build_ocp

    p = load_problem(PROBLEMS / "set1_trunk.yaml", {"model_overrides.strength_scale": 0.5, **FIXED_MESH}).with_intervals(5)
    base = load_problem(PROBLEMS / "set1_trunk.yaml", FIXED_MESH).with_intervals(5)
    ocp, ocp0 = build_ocp(p), build_ocp(base)
    assert ocp.model.muscles[3].max_isometric_force_N == pytest.approx(0.5 * ocp0.model.muscles[3].max_isometric_force_N)
    # weaker muscles need more activation to stand
    assert ocp.standing.success and np.sum(ocp.standing.activation ** 2) > 1.5 * np.sum(ocp0.standing.activation ** 2)


def test_defaults_and_walk_order():
    f = PROBLEMS / "set1_com.yaml"
    p, doc = load_problem(f), read_raw(f)
    assert default_value(p, doc, "effort_scale") == 2700.0
    assert default_value(p, doc, "weights.k_x") == 20.0
    assert default_value(p, doc, "model_overrides.strength_scale") == 1.0
    assert default_value(p, doc, "model_overrides.activation_time_constant_s") == pytest.approx(0.015)
    assert default_value(p, doc, "bounds.activation.1") == 1.0
    with pytest.raises(ValueError, match="not a numeric key"):
        default_value(p, doc, "mesh.scheme")
    pts = plan(f, "effort_scale", [1000.0, 3000.0, 10000.0])
    assert [pt.value for pt in pts] == [2700.0, 3000.0, 10000.0, 1000.0]
    assert pts[0].is_default and not any(pt.is_default for pt in pts[1:])
    assert pts[1].problem.case == "set1_com_effort_scale_3000" and pts[1].problem.effort_scale == 3000.0


@pytest.fixture(scope="module")
def coarse_optimum():
    """set2_cond3 on 20 intervals, re-solved to 1e-10 so that finite differences of re-solves are
    accurate to ~1e-6 relative (the default 1e-6 tolerance would swamp a 1e-3 step). Free excitations: on the
    spline's optimum the re-solves at p +- h are no reference at this scale (the effort term's central difference
    1.5e-3 off the exact value at h = 1e-3 alone, 8e-3 with one MUMPS thread, where the re-solves end elsewhere;
    at 3e-4 the re-solve noise dominates)."""
    from colloc_balance.transcription.ocp import build_ocp
    from colloc_balance.solver.ipopt import Solver

    p0 = load_problem(PROBLEMS / "set2_cond3.yaml", {**FIXED_MESH, "excitation.parameterisation": "mesh"})
    p0 = p0.with_intervals(INTERVALS)
    sol0 = Solver(build_ocp(p0), print_level=0).solve()
    p = replace(p0, solver=replace(p0.solver, tolerance=1e-10, constraint_tolerance=1e-10))
    ocp = build_ocp(p)
    warm = Solver(ocp, warm=True, print_level=0)
    sol = warm.solve(p, sol0)
    assert sol.success
    return p, sol, warm


@pytest.mark.parametrize("param", ["weights.k_theta", "effort_scale"])
def test_exact_sensitivities_match_finite_differences(coarse_optimum, param):
    """d(objective, cost terms, peaks)/dp from the KKT system against central differences of warm
    re-solves at p (1 +- 1e-3; the peaks extrapolated from 1e-3 and 3e-3). Measured agreement: 3e-7 (objective),
    2e-5 (terms), 7e-4 (ankle peak; up to 5.3e-3 beside another worker);
    the finite difference itself carries O(h^2) ~ 1e-6 relative and re-solve noise ~1e-6 / 1e-3."""
    from colloc_balance.solver.local_sensitivity import parametric_sensitivity
    from colloc_balance.transcription.outcomes import peaks

    p, sol, warm = coarse_optimum
    ls = parametric_sensitivity(sol, param)
    assert ls["active_set"]["note"] == "ok" and ls["kkt_residual"] < 1e-8
    v0 = p.effort_scale if param == "effort_scale" else p.weights["k_theta"]
    h = 1e-3 * v0

    def at(v):
        q = replace(p, effort_scale=v) if param == "effort_scale" else p.with_weights(k_theta=v)
        s = warm.solve(q, sol)
        assert s.success
        return s

    up, down = at(v0 + h), at(v0 - h)
    fd = (up.objective - down.objective) / (2 * h)
    assert ls["objective"] == pytest.approx(fd, rel=1e-4)
    for k in ("com", "trunk", "effort"):
        fd = (up.terms[k] - down.terms[k]) / (2 * h)
        assert ls["terms"][k] == pytest.approx(fd, rel=1e-3, abs=1e-9 * abs(up.objective))
    # the peaks curve more than the terms: a central difference at h is O(h^2) off (2.6e-3 on the ankle's at
    # effort_scale); Richardson's extrapolation from h and 3h removes that term: 7e-4 left alone, up to 5.3e-3
    # with the suite's other worker beside it, where the re-solves end a little elsewhere
    pu, pd = peaks(up), peaks(down)
    pu3, pd3 = peaks(at(v0 + 3 * h)), peaks(at(v0 - 3 * h))
    checked = 0
    for k, d in ls["peaks"].items():
        fd_h, fd_3h = (pu[k] - pd[k]) / (2 * h), (pu3[k] - pd3[k]) / (6 * h)
        fd = fd_h + (fd_h - fd_3h) / 8
        if d["note"] != "exact":
            continue
        scale = max(abs(fd), abs(d["derivative"]))
        if scale * v0 < 1e-3:  # the peak moves less than 0.001 unit per unit relative change: noise level
            continue
        assert d["derivative"] == pytest.approx(fd, rel=1e-2), k
        checked += 1
    assert checked >= 2


def test_peak_derivative_says_when_a_peak_jumps():
    from colloc_balance.solver.local_sensitivity import _peak_derivative

    t = np.arange(5.0)
    flat = np.zeros(5)
    # two maxima 5e-5 apart: the peak jumps between them
    d, note = _peak_derivative(t, np.array([0, 1.0, 0.2, 0.99995, 0]), flat, np.array([0, 1, 0, 2.0, 0]), flat)
    assert np.isnan(d) and "jumps" in note
    # a peak on a sample with zero rate: the interpolant's peak is that sample, its derivative the sample's
    d, note = _peak_derivative(t, np.array([0, 1.0, 0.2, 0.5, 0]), flat, np.array([0, 1, 0, 2.0, 0]), flat)
    assert d == pytest.approx(1.0) and note == "exact"
    d, note = _peak_derivative(t[:3], np.array([0, -2.0, 0.5]), flat[:3], np.array([0, 1.0, 0]), flat[:3])
    assert d == pytest.approx(-1.0)  # |x| peaks at a negative sample
    d, note = _peak_derivative(t[:3], np.array([0, -2.0, -0.5]), flat[:3], np.array([0, 1.0, 0]), flat[:3], signed=1)
    assert d == 0.0 and "zero" in note


def test_peak_derivative_of_an_interior_maximum_matches_finite_differences():
    """Between samples the peak moves with the samples and their rates (the envelope theorem at the maximum)."""
    from colloc_balance.solver.local_sensitivity import _peak_derivative
    from colloc_balance.transcription.outcomes import peak_of

    t = np.linspace(0.0, 1.0, 6)

    def samples(a):  # y = sin(a t), a peak between samples for a = 2.2
        return np.sin(a * t), a * np.cos(a * t)

    y, dy = samples(2.2)
    d, note = _peak_derivative(t, y, dy, t * np.cos(2.2 * t), np.cos(2.2 * t) - 2.2 * t * np.sin(2.2 * t))
    eps = 1e-6
    fd = (peak_of(t, *samples(2.2 + eps)).value - peak_of(t, *samples(2.2 - eps)).value) / (2 * eps)
    assert note == "exact" and d == pytest.approx(fd, rel=1e-6, abs=1e-9)


@pytest.mark.slow(seconds=35)
def test_sensitivity_command_writes_points_table_and_plot_and_resumes(tmp_path):
    out = tmp_path / "sens"
    cmd = [sys.executable, "-m", "colloc_balance.cli", "sensitivity", str(PROBLEMS / "set1_trunk.yaml"),
           "--param", "effort_scale", "--values", "2000,4000", "--intervals", COMMAND_INTERVALS, "--out", str(out), "--set", "mesh.convergence.enabled=false"]
    r = subprocess.run(cmd, capture_output=True, text=True)
    assert r.returncode == 0, r.stdout + r.stderr
    rows = list(csv.DictReader((out / "sensitivity.csv").open()))
    assert [float(x["value"]) for x in rows] == [2000.0, 2700.0, 4000.0]
    assert [x["is_default"] for x in rows] == ["False", "True", "False"]
    assert all(x["success"] == "True" for x in rows)
    # a dearer effort buys less of it: the effort itself (term / its weight) must not rise with the weight
    eff = [float(x["term_effort"]) / float(x["value"]) for x in rows]
    assert eff[0] >= eff[1] >= eff[2]
    assert (out / "sensitivity.png").stat().st_size > 10_000
    from conftest import assert_page_resolves

    page = assert_page_resolves(out / "index.html")
    import re

    assert 'src="sensitivity.png"' in page
    assert len(set(re.findall(r'href="([^"]+/index.html)"', page))) == 3  # every point's page
    summ = json.loads((out / "set1_trunk_effort_scale_4000" / "summary.json").read_text())
    assert summ["attempts"][0]["start"] == "warm from effort_scale = 2700"
    assert summ["local_sensitivity"]["parameter"] == "effort_scale"
    assert "KKT solve failed" not in summ["local_sensitivity"]["active_set"]["note"]  # a warm-started optimum
    assert "d_objective" in rows[0] and rows[0]["d_peak_trunk_deg_note"]
    r2 = subprocess.run(cmd, capture_output=True, text=True)
    assert r2.returncode == 0 and r2.stdout.count("finished before, kept") == 3
