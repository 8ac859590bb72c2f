"""The 3D model end to end on a coarse mesh (CI-sized): a sideways perturbation with independent legs,
solved, checked and written: the feet held, the per-foot support, the body thrown toward the side the
floor leaves, the legs responding differently, and every result file.

One 3D solve only (~150 s for the solve and ~50 s for the checks on 2 cores, most of the 3D tests' time): the
backward direction and identical legs differ from it only in the platform axis and the excitation map, both tested
without solving (test_model_3d.py); that identical legs also respond alike is no longer checked on a solve.
Coarse meshes (8-10 intervals) converge but do not pass the forward verdict (their per-interval error is several
degrees): the verdicts on the default mesh are measured by benchmarks/model_3d.py."""
from __future__ import annotations

import json
from pathlib import Path

import numpy as np
import pytest

from colloc_balance.studies.case import run_case
from colloc_balance.problem.problem_file import load_problem

PROBLEMS = Path(__file__).resolve().parent.parent / "problems" / "3d"
FIXED_MESH = {"mesh.convergence.enabled": False}  # one mesh: mesh convergence has its own tests (test_refinement.py)


@pytest.mark.figures  # the 3D figure and two-view animation are drawn here only
@pytest.mark.slow(seconds=250)
def test_3d_sideways_case_with_independent_legs(tmp_path):
    from colloc_balance.transcription.outcomes import peaks_3d

    # free excitations: the spline on 8 intervals (0.19 s, longer than its knots' spacing) let the feet drift by
    # 9 cm and took 300 s here; the test is about the direction and the independent legs
    problem = load_problem(PROBLEMS / "sideways_right.yaml", {**FIXED_MESH, "excitation.parameterisation": "mesh"})
    problem = problem.with_intervals(8)
    sol, summ = run_case(problem, tmp_path, print_level=0, log=lambda *_: None)
    _feet_are_held(summ)
    np.testing.assert_allclose(sol.ocp.model.platform_axis, (0.0, 0.0, -1.0), atol=1e-15)
    # the floor moves toward +z (right): relative to it the body is thrown left, and the legs differ
    p = peaks_3d(sol)
    assert p["hat_roll_deg"] > 1.0
    assert abs(p["hip_adduction_r_deg"] - p["hip_adduction_l_deg"]) > 0.5 or \
        abs(p["knee_flexion_r_deg"] - p["knee_flexion_l_deg"]) > 0.5
    names = [m.name for m in sol.ocp.model.muscles]
    e = sol.excitations
    assert np.abs(e[names.index("soleus_r")] - e[names.index("soleus_l")]).max() > 1e-3  # not tied together
    _result_files(tmp_path / problem.case)


def _feet_are_held(summ):
    assert summ["solver"]["success"], summ["solver"]["status"]
    assert summ["acceptance"]["collocation"]["accepted"]
    # Baumgarte-stabilised constraints: on 8 intervals (0.19 s long) the feet drift by ~1 cm at most (1.02 cm
    # measured sideways; 9 um on the 50-interval mesh); a foot that came loose would move by decimetres
    assert summ["peaks_3d"]["constraint_residual_max"] < 2e-2
    for foot, d in summ["cop"]["per_foot"].items():  # each CoP inside its sole, each foot loaded
        assert d["heel_m"] - 1e-6 <= d["cop_u_min_m"] and d["cop_u_max_m"] <= d["toe_m"] + 1e-6, foot
        assert d["sole_v_min_m"] - 1e-6 <= d["cop_v_min_m"] and d["cop_v_max_m"] <= d["sole_v_max_m"] + 1e-6, foot
        assert d["fy_min_N"] >= -1e-3, foot


def _result_files(folder):
    on_disk = json.loads((folder / "summary.json").read_text())
    assert on_disk["legs"] == "independent" and on_disk["direction_deg"] == 90.0
    mot = (folder / "joint_angles.mot").read_text().splitlines()
    header = mot[mot.index("endheader") + 1].split("\t")
    for c in ("pelvis_tz", "pelvis_list", "hip_adduction_l", "knee_angle_r", "subtalar_angle_l", "mtp_angle_r"):
        assert c in header, c
    sto = (folder / "states.sto").read_text()
    assert "/forceset/glut_med1_l/activation" in sto and "/jointset/hip_l/hip_rotation_l/value" in sto
    csv_head = (folder / "trajectories.csv").read_text().splitlines()[0].split(",")
    assert "pelvis_ty_m" in csv_head and "calcn_l_fy_N" in csv_head and "hip_rotation_r_deg" in csv_head
    assert (folder / "trajectories.png").stat().st_size > 10_000
