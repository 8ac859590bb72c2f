"""The 3D model: format, tree, feet constraints, standing, constrained forward dynamics, problem keys,
and (with ../shared) the import and check-model against OpenSim."""
from __future__ import annotations

import subprocess
import sys

import casadi as ca
import numpy as np
import pytest
import yaml

from colloc_balance.dynamics import multibody
from colloc_balance.dynamics.system import build_dynamics, mass_matrix_and_bias
from colloc_balance.model.schema import ModelFileError, load_model, model_from_dict
from colloc_balance.transcription.layout import excitation_map
from colloc_balance.transcription.ocp import directed_model
from colloc_balance.problem.problem_file import load_problem
from colloc_balance.problem.sections import ProblemFileError
from colloc_balance.transcription.standing import solve_standing

from conftest import ROOT, UNPINNED_ENV, assert_same_model_file

MODEL_3D = ROOT / "models" / "gait2392_3d.yaml"


@pytest.fixture(scope="module")
def model3d():
    return load_model(MODEL_3D)


@pytest.fixture(scope="module")
def dyn3d(model3d):
    return build_dynamics(model3d)


def test_shipped_3d_model_shape(model3d):
    assert model3d.is_3d and model3d.contact is None
    assert model3d.n_q == 20 and model3d.n_muscles == 92
    assert [f.body for f in model3d.feet] == ["calcn_r", "calcn_l"]
    assert [f.locked_coordinates for f in model3d.feet] == [("mtp_angle_r",), ("mtp_angle_l",)]
    assert abs(model3d.total_mass_kg - 75.1646) < 1e-3  # gait2392's mass (formulation section 3)
    for m in model3d.muscles:  # the importer's own validation errors (per muscle, worst coordinate)
        assert m.path.rms_length_error_mm < 1.0 and m.path.rms_moment_arm_error_mm < 2.0, m.name


def _doc():
    return yaml.safe_load(MODEL_3D.read_text())


@pytest.mark.parametrize("edit, key", [
    (lambda d: d["joints"][0].update(translation_m={"x": [0.0], "y": [0.0], "z": [0.0]}), "joints[0].translation_m"),
    (lambda d: d["feet"][0].update(body="no_such_body"), "feet[0].body"),
    (lambda d: d["feet"][1].update(locked_coordinates=["nope"]), "feet[1].locked_coordinates"),
    (lambda d: d.update(contact={"body": "pelvis", "heel_x_m": 0, "toe_x_m": 1, "sole_y_m": 0}), "contact"),
    (lambda d: d["frames"].append("pelvis"), "frames"),
    (lambda d: d["joints"][0].pop("range_m"), "joints[0].range_m"),
])
def test_bad_3d_model_files_name_the_key(edit, key):
    d = _doc()
    edit(d)
    with pytest.raises(ModelFileError) as exc:
        model_from_dict(d, "m3d.yaml")
    assert f"key '{key}'" in str(exc.value)


def test_slider_joint_inverse_dynamics_is_newton():
    """A 2 kg block on a slider along x on the moving platform: tau = m (qdd + ap), platform force equal."""
    doc = {"format": "colloc_balance.model/1", "name": "block", "gravity_m_s2": [0, -9.81, 0], "root": "platform",
           "frames": ["platform"], "platform_axis": [1, 0, 0], "root_offset_m": [0, 0, 0],
           "bodies": [{"name": "block", "mass_kg": 2.0, "com_m": [0.1, 0.2, 0], "inertia_kg_m2": [1, 1, 1, 0, 0, 0]}],
           "joints": [{"name": "s", "type": "slider", "parent": "platform", "child": "block", "coordinate": "x",
                       "axis": [1, 0, 0], "parent_offset_m": [0, 0, 0], "child_offset_m": [0, 0, 0],
                       "range_m": [-1, 1], "default_m": 0}],
           "hat": {"body": "block", "forward_sign": 1}, "passive_moments": {"source": "-", "coordinates": []},
           "muscles": [], "feet": [{"body": "block", "heel_x_m": 0, "toe_x_m": 0.2, "medial_z_m": -0.05,
                                    "lateral_z_m": 0.05, "sole_y_m": 0}]}
    m = model_from_dict(doc)
    d = build_dynamics(m)
    fp, tau = d.inverse_dynamics([0.3], [0.5], [1.5], 0.2, 0.1, -2.0)
    assert float(tau) == pytest.approx(2.0 * (1.5 - 2.0), abs=1e-12)
    assert float(fp) == pytest.approx(2.0 * (1.5 - 2.0), abs=1e-12)


def test_feet_constraints_at_rest_and_jacobian(model3d, dyn3d):
    q0 = np.array(model3d.default_posture_rad())
    assert np.max(np.abs(np.array(dyn3d.constraints(q0)[0]))) < 1e-14
    rng = np.random.default_rng(3)
    q = q0 + rng.normal(0, 0.05, len(q0))
    jac = np.array(dyn3d.constraints(q)[1])
    h = 1e-6
    for i in rng.choice(len(q), 6, replace=False):
        e = np.zeros(len(q))
        e[i] = h
        fd = (np.array(dyn3d.constraints(q + e)[0]) - np.array(dyn3d.constraints(q - e)[0])).ravel() / (2 * h)
        np.testing.assert_allclose(jac[:, i], fd, atol=1e-8)  # central differences: truncation ~h^2


def test_orientation_rows_are_angular_velocity_at_rest(model3d, dyn3d):
    """At phi = 0 the orientation rows' J qd is the foot's angular velocity: the multipliers are moments."""
    s = multibody.tree_symbols(model3d)
    omega = ca.Function("w", [s.q, s.qd], [s.omegas["calcn_r"], ca.jacobian(s.origins["calcn_r"], s.q) @ s.qd])
    q0 = np.array(model3d.default_posture_rad())
    qd = np.random.default_rng(1).normal(0, 1, len(q0))
    w, v = (np.array(x).ravel() for x in omega(q0, qd))
    jqd = np.array(dyn3d.constraints(q0)[1]).dot(qd)
    np.testing.assert_allclose(jqd[:3], v, atol=1e-12)
    np.testing.assert_allclose(jqd[3:6], w, atol=1e-12)


def test_standing_3d_holds_both_feet(model3d, dyn3d):
    st = solve_standing(model3d, dyn=dyn3d)
    assert st.success, st.status
    assert st.equilibrium_residual_N_m < 1e-6
    lam = st.multipliers
    weight = model3d.body_weight_N
    fy = np.array([lam[1], lam[8]])
    assert fy.sum() == pytest.approx(weight, rel=1e-6)  # static: the feet carry the body weight
    # symmetric model, symmetric posture; not to round-off, as each leg's muscle paths are their own fit (soleus's
    # coefficients differ in the 6th digit between legs): measured 2.8e-4 apart
    assert fy[0] == pytest.approx(fy[1], rel=2e-3)
    assert np.all(np.array(dyn3d.foot_support(lam)) >= -1e-6 * weight)


def test_constrained_forward_dynamics_match_the_collocation_residuals(model3d, dyn3d):
    """The forward simulation's qdd satisfies the collocation's inverse-dynamics residual (with the
    multipliers it implies) and the stabilised constraint rows, at a random state."""
    from colloc_balance.verify.simulate import constrained_accelerations

    n = model3d.n_q
    q, qd, tau = ca.SX.sym("q", n), ca.SX.sym("qd", n), ca.SX.sym("tau", n)
    mass, bias = mass_matrix_and_bias(dyn3d)
    rhs = tau - bias(q, qd, 0.0, 0.1, -1.0)
    qdd_fn = ca.Function("qdd", [q, qd, tau], [constrained_accelerations(dyn3d, mass(q), rhs, q, qd)])
    rng = np.random.default_rng(7)
    q0 = np.array(model3d.default_posture_rad()) + rng.normal(0, 0.02, n)
    qd0, tau0 = rng.normal(0, 0.5, n), rng.normal(0, 20, n)
    qdd = np.array(qdd_fn(q0, qd0, tau0)).ravel()
    acc = np.array(dyn3d.constraint_acceleration(q0, qd0, qdd)).ravel()
    assert np.max(np.abs(acc)) < 1e-9
    _, need = dyn3d.inverse_dynamics(q0, qd0, qdd, 0.0, 0.1, -1.0)
    jac = np.array(dyn3d.constraints(q0)[1])
    lam, *_ = np.linalg.lstsq(jac.T, np.array(need).ravel() - tau0, rcond=None)
    np.testing.assert_allclose(jac.T @ lam, np.array(need).ravel() - tau0, atol=1e-8)


def test_identical_legs_map_each_left_muscle_to_its_right_mate(model3d):
    s = excitation_map(model3d, "identical")
    names = [m.name for m in model3d.muscles]
    assert s.shape == (92, 46) and np.all(s.sum(axis=1) == 1)
    for i, n in enumerate(names):
        j = names.index(n[:-2] + "_r")
        assert np.argmax(s[i]) == np.argmax(s[j])
    assert np.array_equal(excitation_map(model3d, "independent"), np.eye(92))


def test_direction_turns_the_platform_axis(model3d):
    assert directed_model(model3d, 0.0) is model3d
    np.testing.assert_allclose(directed_model(model3d, 90.0).platform_axis, (0.0, 0.0, -1.0), atol=1e-15)


def _write(tmp_path, name, text):
    p = tmp_path / name
    p.write_text(text)
    return p


def test_sagittal_model_refuses_sideways_and_legs(tmp_path):
    base = ROOT / "problems" / "base.yaml"
    p = _write(tmp_path, "side.yaml", f"extends: {base}\ncase: side\nperturbation: {{direction_deg: 90}}\n")
    with pytest.raises(ProblemFileError) as exc:
        load_problem(p)
    assert "perturbation.direction_deg" in str(exc.value) and "sagittal" in str(exc.value)
    p = _write(tmp_path, "legs.yaml", f"extends: {base}\ncase: legs\nexcitation: {{legs: independent}}\n")
    with pytest.raises(ProblemFileError) as exc:
        load_problem(p)
    assert "excitation.legs" in str(exc.value)
    p = _write(tmp_path, "fwd.yaml", f"extends: {base}\ncase: fwd\nperturbation: {{direction_deg: 180}}\n")
    prob = load_problem(p)
    assert prob.direction_deg == 180.0 and prob.perturbation.direction == 1.0  # = direction: forward


def test_3d_problem_files(model3d):
    p = load_problem(ROOT / "problems" / "3d" / "sideways_right.yaml")
    assert p.direction_deg == 90.0 and p.excitation.legs == "independent"
    p = load_problem(ROOT / "problems" / "3d" / "set2_cond4.yaml")
    assert p.excitation.legs == "identical" and p.weights["k_theta"] == 200.0 and p.effort_scale == 1350.0
    cases = yaml.safe_load((ROOT / "problems" / "3d" / "table2.yaml").read_text())["cases"]
    sag = yaml.safe_load((ROOT / "problems" / "table2.yaml").read_text())["cases"]
    assert cases == sag  # the same 23 cases and warm starts
    for c in cases:
        a = load_problem(ROOT / "problems" / "3d" / c["problem"])
        b = load_problem(ROOT / "problems" / c["problem"])
        assert a.weights == b.weights and a.case == b.case
        assert a.mesh == b.mesh  # the same first mesh, mesh loop and tolerances as the sagittal cases


@pytest.mark.slow(seconds=55)
def test_import_3d_reproduces_shipped_model(gait2392_osim, tmp_path):
    """On two BLAS/OpenMP threads (the sagittal import in test_opensim_checks.py runs on one): the shipped file."""
    out = tmp_path / "again3d.yaml"
    env = {**UNPINNED_ENV, "OMP_NUM_THREADS": "2", "OPENBLAS_NUM_THREADS": "2"}
    proc = subprocess.run([sys.executable, "-m", "colloc_balance.cli", "import-osim", str(gait2392_osim),
                           "--reduction", "3d", "--out", str(out)], capture_output=True, text=True, env=env)
    assert proc.returncode == 0, proc.stderr[-2000:]
    assert "MISSES TARGET" not in proc.stdout
    assert_same_model_file(out.read_text(), MODEL_3D.read_text())


@pytest.mark.slow
def test_check_model_3d_passes(gait2392_osim, capsys):
    from colloc_balance.opensim import check_model

    assert check_model.run(MODEL_3D, gait2392_osim, n_samples=30, seed=4)
    out = capsys.readouterr().out
    assert "PASS" in out and "inverse dynamics, generalised forces" in out



def test_unloaded_foot_has_no_cop_range(model3d, dyn3d):
    """A foot that carries < 1 % of body weight has no defined CoP: those points are left out of its
    CoP range (the sideways optimum unloads one foot for ~0.2 s) and counted."""
    from types import SimpleNamespace

    from colloc_balance.transcription.outcomes import feet_3d

    extra = {}
    for f in model3d.feet:
        extra[f"{f.body}_cop_u_m"] = np.array([0.05, 0.06, 9.0, 0.07, 0.08])   # 9 m: a CoP of Fy ~ 0
        extra[f"{f.body}_cop_v_m"] = np.array([0.0, 0.01, -7.0, 0.0, 0.0])
        extra[f"{f.body}_fy_N"] = np.array([300.0, 200.0, 0.5, 250.0, 300.0])
    sol = SimpleNamespace(ocp=SimpleNamespace(model=model3d, dyn=dyn3d), extra=extra)
    out = feet_3d(sol)["calcn_r"]
    assert out["unloaded_points"] == 1  # only the point whose Fy is 0.5 N; its CoP of 9 m is not a maximum
    assert out["cop_u_max_m"] == 0.08 and out["cop_v_min_m"] == 0.0 and out["fy_min_N"] == 0.5


def test_the_3d_base_of_support_spans_both_soles_and_holds_quiet_standings_com(model3d, dyn3d, model):
    """Along the platform's axis both feet's sole rectangles reach from the heels to the toes: the same foot
    length as the sagittal model's heel-to-toe line (within 2 mm: the 3D feet are turned out a little), with the
    quiet-standing CoM over them."""
    from colloc_balance.dynamics.contact import support_interval_m

    rear, front = support_interval_m(model3d, dyn3d.sole_planes)
    length_2d = model.contact.toe_x_m - model.contact.heel_x_m
    assert front - rear == pytest.approx(length_2d, abs=2e-3)
    z = np.zeros(model3d.n_q)
    com = np.array(dyn3d.com(model3d.default_posture_rad(), z, z, 0.0, 0.0, 0.0)[0]).ravel()
    assert rear < float(com @ np.asarray(model3d.platform_axis)) < front
    with pytest.raises(ValueError, match="sole planes"):
        support_interval_m(model3d)
