"""The 3D model end to end on a coarse mesh (CI-sized), run as a user runs it: ``examples/sideways_3d.py``, a
sideways perturbation with independent legs, solved, checked and written: the feet held, the per-foot support, the
body thrown toward the side the floor leaves, the legs responding differently, and every result file.

One 3D solve only (~2 minutes on 2 cores with its checks, most of the 3D tests' time; the example itself is run here
rather than once more in test_examples.py): the backward direction and identical legs differ from it only in the
platform axis and the excitation map, both tested without solving (test_model_3d.py). Coarse meshes (8-10
intervals) converge but do not pass the forward verdict (their per-interval error is several degrees): the verdicts
on the default mesh are measured by benchmarks/model_3d.py."""
from __future__ import annotations

import csv
import json
import subprocess
import sys
import warnings
from pathlib import Path

import numpy as np
import pytest

EXAMPLE = Path(__file__).resolve().parent.parent / "examples" / "sideways_3d.py"


@pytest.mark.figures  # the 3D figure and two-view animation are drawn here only (the subprocess inherits it)
@pytest.mark.slow(seconds=250)
def test_3d_sideways_case_with_independent_legs(tmp_path):
    # the example's free excitations on 8 intervals: the spline on 8 intervals (0.19 s, longer than its knots'
    # spacing) let the feet drift by 9 cm and took 300 s here; the test is about the direction and the legs
    out = tmp_path / "out"
    proc = subprocess.run([sys.executable, str(EXAMPLE), "--intervals", "8", "--out", str(out)], cwd=tmp_path,
                          capture_output=True, text=True, timeout=900)
    assert proc.returncode == 0, proc.stdout[-2000:] + proc.stderr[-2000:]
    assert "right" in proc.stdout and "left" in proc.stdout  # the per-leg peaks it prints
    folder = out / "sideways_right"
    summ = json.loads((folder / "summary.json").read_text())
    _feet_are_held(summ)
    # the floor moves toward the right: relative to it the body is thrown the other way (its largest excursion in
    # the first 0.4 s is opposite to the platform's displacement), it rolls, and the legs differ
    with (folder / "trajectories.csv").open() as fh:
        rows = list(csv.DictReader(fh))
    t = np.array([float(r["time_s"]) for r in rows])
    com = np.array([float(r["com_x_cm"]) for r in rows])
    platform = np.array([float(r["platform_x_m"]) for r in rows])
    early = np.flatnonzero(t <= 0.4)
    k = early[np.argmax(np.abs(com[early]))]
    assert abs(com[k]) > 0.1 and com[k] * platform[k] < 0, (t[k], com[k], platform[k])
    p = summ["peaks_3d"]
    assert p["hat_roll_deg"] > 1.0
    assert abs(p["hip_adduction_r_deg"] - p["hip_adduction_l_deg"]) > 0.5 or \
        abs(p["knee_flexion_r_deg"] - p["knee_flexion_l_deg"]) > 0.5
    soleus_r = np.array([float(r["excitation_soleus_r"]) for r in rows])
    soleus_l = np.array([float(r["excitation_soleus_l"]) for r in rows])
    assert np.abs(soleus_r - soleus_l).max() > 1e-3  # not tied together
    _result_files(folder)
    assert (folder / "index.html").is_file() and (folder / "motion.gif").stat().st_size > 10_000
    from colloc_balance.opensim.bridge import opensim_available
    from conftest import SHARED_OSIM

    if opensim_available() and SHARED_OSIM.is_file():  # CI and developer machines: a user's clone has no ../shared
        _opensim_moves_the_com_as_we_do(folder)
    else:  # shown in the test summary, as a skip would be, without skipping the checks above
        warnings.warn(f"OpenSim's reading of states.sto not checked: needs the opensim package and {SHARED_OSIM}")


def _opensim_moves_the_com_as_we_do(folder):
    """OpenSim, posing the full gait2392 from states.sto (every coordinate's value and speed), finds the whole-body
    CoM along the platform's axis, relative to the platform, where trajectories.csv has it, and its velocity
    (measured 2e-5 cm and 1.6e-3 cm/s apart, against an excursion of centimetres: the 3D model is gait2392's tree)."""
    from conftest import SHARED_OSIM

    from colloc_balance.opensim.bridge import run_task
    from colloc_balance.model.schema import load_model
    from colloc_balance.problem.problem_file import load_problem
    from colloc_balance.transcription.ocp import directed_model

    out = run_task("sto_kinematics", {"osim": str(SHARED_OSIM), "sto": str(folder / "states.sto")})
    problem = load_problem(EXAMPLE.parent.parent / "problems" / "3d" / "sideways_right.yaml")
    axis = np.asarray(directed_model(load_model(problem.model_file), problem.direction_deg).platform_axis)
    with (folder / "trajectories.csv").open() as fh:
        rows = list(csv.DictReader(fh))
    ours = {k: np.array([float(r[k]) for r in rows]) for k in ("com_x_cm", "com_vel_cm_s", "platform_x_m",
                                                                  "platform_v_m_s")}
    along = out["com"] @ axis - ours["platform_x_m"]
    gap_cm = np.max(np.abs(100 * (along - along[0]) - ours["com_x_cm"]))
    gap_cm_s = np.max(np.abs(100 * (out["com_velocity"] @ axis - ours["platform_v_m_s"]) - ours["com_vel_cm_s"]))
    print(f"OpenSim's CoM from states.sto: {gap_cm:.2e} cm, {gap_cm_s:.2e} cm/s from ours")
    assert gap_cm < 1e-3 and gap_cm_s < 0.02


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
    assert "/jointset/hip_l/hip_rotation_l/speed" in sto and "/jointset/ground_pelvis/pelvis_tz/speed" in sto
    csv_head = (folder / "trajectories.csv").read_text().splitlines()[0].split(",")
    assert "pelvis_ty_m" in csv_head and "calcn_l_fy_N" in csv_head and "hip_rotation_r_deg" in csv_head
    assert (folder / "trajectories.png").stat().st_size > 10_000
