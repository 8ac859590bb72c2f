"""The 3D model's mirror symmetry, checked on the full model's own dynamics at random symmetric states: the
equations the symmetric half model drops are zero or equal to the ones it keeps."""
from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest

from colloc_balance.dynamics.symmetry import PELVIS_LATERAL, sagittal_half
from colloc_balance.model.schema import load_model

MODELS = Path(__file__).resolve().parent.parent / "models"


@pytest.fixture(scope="module")
def full():
    from colloc_balance.dynamics.system import build_dynamics

    model = load_model(MODELS / "gait2392_3d.yaml")
    return model, build_dynamics(model), sagittal_half(model)


def _symmetric_states(model, half, rng, spread_rad: float = 0.2):
    """(q, qd, qdd) of the full model on the symmetric motion: random half columns expanded."""
    q0 = np.asarray(model.default_posture_rad(), float)
    q_h = q0[half.kept_q_rows] + rng.normal(0.0, spread_rad, half.n_q)
    return tuple(half.expand_q @ v for v in (q_h, rng.normal(0.0, 1.0, half.n_q), rng.normal(0.0, 3.0, half.n_q)))


def _left_rows(model, half):
    """(left leg rows, their right mates' rows) of the full model's coordinates."""
    coords = list(model.coordinates)
    right = [c for c in half.coordinates if c.endswith("_r")]
    return [coords.index(c[:-2] + "_l") for c in right], [coords.index(c) for c in right]


def test_the_half_has_the_pelvis_sagittal_coordinates_one_leg_its_muscles_and_one_foot(full):
    model, _, half = full
    assert half.coordinates[:3] == ("pelvis_tx", "pelvis_ty", "pelvis_tilt") and half.n_q == 10
    assert half.n_m == 46 and all(m.endswith("_r") for m in half.muscles)
    assert half.expand_lam.shape == (14, 7) and half.expand_q.shape == (20, 10) and half.expand_m.shape == (92, 46)
    sagittal = load_model(MODELS / "gait2392_sagittal.yaml")
    with pytest.raises(ValueError, match="3D models"):
        sagittal_half(sagittal)


def test_dropped_equations_vanish_or_repeat_the_kept_ones_on_symmetric_motion(full):
    """Inverse dynamics (N m, N): the lateral pelvis rows are zero and every left leg row equals its right mate's,
    to rounding (1e-9 of the largest moment); so are the constraint residuals' and the feet forces' rows, the left
    foot's multipliers mirrored by ``expand_lam``."""
    model, dyn, half = full
    coords = list(model.coordinates)
    left, right = _left_rows(model, half)
    rng = np.random.default_rng(7)
    for _ in range(3):
        q, qd, qdd = _symmetric_states(model, half, rng)
        _, tau = dyn.inverse_dynamics(q, qd, qdd, 0.01, 0.2, 3.0)
        tau = np.array(tau).ravel()
        scale = np.abs(tau).max()
        assert np.abs(tau[[coords.index(c) for c in PELVIS_LATERAL]]).max() < 1e-9 * scale
        np.testing.assert_allclose(tau[left], tau[right], atol=1e-9 * scale)

        phi, jac = (np.array(v) for v in dyn.constraints(q))
        phi = phi.ravel()
        n_r = len(half.kept_c_rows)
        np.testing.assert_allclose(phi[n_r:], np.diag(half.expand_lam[n_r:]) * phi[:n_r], atol=1e-12)

        lam_r = rng.normal(0.0, 300.0, n_r)  # any right-foot wrench, the left one its mirror
        forces = jac.T @ (half.expand_lam @ lam_r)
        fscale = np.abs(forces).max()
        assert np.abs(forces[[coords.index(c) for c in PELVIS_LATERAL]]).max() < 1e-9 * fscale
        np.testing.assert_allclose(forces[left], forces[right], atol=1e-9 * fscale)
        # without the mirror signs the left foot's wrench would push the pelvis sideways
        wrong = jac.T @ np.concatenate([lam_r, lam_r])
        assert np.abs(wrong[[coords.index(c) for c in PELVIS_LATERAL]]).max() > 1e-3 * fscale


def test_left_muscle_paths_are_their_right_mates_within_the_path_fits(full):
    """Musculotendon lengths (m) and moment arms: each left muscle's equals its right mate's to the per-leg path
    fits' difference. Measured worst over 20 postures: 0.02 mm at standing, 0.03 mm within 0.05 rad of it, 0.12 mm
    within 0.2 rad (beyond the fits' box, 0.4 rad, the polynomials part). Limit 0.1 mm within 0.1 rad; moment arms
    (the paths' derivatives) 0.28 mm measured there, limit 0.5 mm (arms are 10-60 mm)."""
    model, dyn, half = full
    left_m = [list(m.name for m in model.muscles).index(n[:-2] + "_l") for n in half.muscles]
    left, right = _left_rows(model, half)
    rng = np.random.default_rng(3)
    for _ in range(3):
        q, qd, _ = _symmetric_states(model, half, rng, spread_rad=0.1)
        l_mt, _, arms = (np.array(v) for v in dyn.paths(q, qd))
        l_mt = l_mt.ravel()
        assert np.abs(l_mt[left_m] - l_mt[half.kept_m_rows]).max() < 1e-4
        # a left muscle's arm about a left coordinate is its mate's about the right one
        np.testing.assert_allclose(arms[np.ix_(left, left_m)], arms[np.ix_(right, half.kept_m_rows)], atol=5e-4)


# ---------------------------------------------------------------- the half model's dynamics and problem key
PROBLEMS = Path(__file__).resolve().parent.parent / "problems" / "3d"


def test_the_half_dynamics_are_the_full_equations_projected_on_the_symmetric_motion(full):
    """At random symmetric states: the half's inverse dynamics, muscle and passive moments are E^T of the full
    model's (1e-9 of the largest); its mass matrix is E^T M E, symmetric positive definite; its constraint rows are
    the symmetric sum (twice the right foot's), and its multipliers the right foot's own wrench: J_h^T lam_h equals
    E^T J^T E_lam lam_h."""
    from colloc_balance.dynamics.symmetry import half_dynamics, half_model
    from colloc_balance.dynamics.system import mass_matrix_and_bias

    model, dyn, half = full
    model_h = half_model(model, half)
    dyn_h = half_dynamics(dyn, half, model_h)
    assert (model_h.n_q, model_h.n_muscles, dyn_h.n_c, dyn_h.muscle_copies) == (10, 46, 7, 2)
    assert model_h.body_weight_N == model.body_weight_N
    E, Em, El = half.expand_q, half.expand_m, half.expand_lam
    rng = np.random.default_rng(11)
    mass_h, _ = mass_matrix_and_bias(dyn_h)
    mass, _ = mass_matrix_and_bias(dyn)
    for _ in range(3):
        q, qd, qdd = _symmetric_states(model, half, rng)
        qh, qdh, qddh = q[half.kept_q_rows], qd[half.kept_q_rows], qdd[half.kept_q_rows]
        tau = np.array(dyn.inverse_dynamics(q, qd, qdd, 0.01, 0.2, 3.0)[1]).ravel()
        tau_h = np.array(dyn_h.inverse_dynamics(qh, qdh, qddh, 0.01, 0.2, 3.0)[1]).ravel()
        np.testing.assert_allclose(tau_h, E.T @ tau, atol=1e-9 * np.abs(tau).max())
        ft = rng.uniform(0.0, 1.0, half.n_m)
        mm = np.array(dyn.muscle_moments(q, Em @ ft)).ravel()
        np.testing.assert_allclose(np.array(dyn_h.muscle_moments(qh, ft)).ravel(), E.T @ mm,
                                   atol=1e-9 * np.abs(mm).max())
        m_h = np.array(mass_h(qh))
        np.testing.assert_allclose(m_h, E.T @ np.array(mass(q)) @ E, atol=1e-9 * np.abs(m_h).max())
        assert np.linalg.eigvalsh(0.5 * (m_h + m_h.T)).min() > 0
        phi, jac = (np.array(v) for v in dyn.constraints(q))
        phi_h, jac_h = (np.array(v) for v in dyn_h.constraints(qh))
        np.testing.assert_allclose(phi_h.ravel(), 2 * phi.ravel()[:7], atol=1e-12)
        lam = rng.normal(0.0, 300.0, 7)
        np.testing.assert_allclose(jac_h.T @ lam, E.T @ jac.T @ El @ lam, atol=1e-9 * np.abs(jac_h.T @ lam).max())


def test_symmetry_key_auto_picks_the_half_only_where_the_motion_stays_symmetric():
    from colloc_balance.problem.problem_file import load_problem
    from colloc_balance.problem.sections import ProblemFileError

    backward = load_problem(PROBLEMS / "set1_com.yaml")
    assert backward.symmetry == "sagittal" and backward.canonical()["symmetry"] == "sagittal"
    whole = load_problem(PROBLEMS / "set1_com.yaml", {"symmetry": "none"})
    assert whole.symmetry == "none" and whole.canonical()["symmetry"] == "none"
    assert "symmetry" not in whole.legacy[0] and backward.legacy[0]["symmetry"] == "sagittal"  # version 1 kept
    assert whole.config_hash() != backward.config_hash()  # another NLP, its own hash
    # the whole model's problems keep their hashes whether the key is written or not
    sideways = load_problem(PROBLEMS / "sideways_right.yaml")
    assert sideways.symmetry == "none"
    assert load_problem(PROBLEMS / "sideways_right.yaml", {"symmetry": "auto"}).config_hash() == sideways.config_hash()
    for overrides, why in (({"perturbation.direction_deg": 90}, "sagittal axis"),
                           ({"excitation.legs": "independent"}, "independent"),
                           ({"bounds.joints_deg": {"knee_flexion_r": [-5.0, 60.0]}}, "bounds.joints_deg"),
                           ({"model_overrides": {"strength_scale_of": {"soleus_r": 0.5}}}, "mirror images")):
        assert load_problem(PROBLEMS / "set1_com.yaml", overrides).symmetry == "none", overrides
        with pytest.raises(ProblemFileError, match=f"symmetry.*{why}"):
            load_problem(PROBLEMS / "set1_com.yaml", {**overrides, "symmetry": "sagittal"})
    both = {"bounds.joints_deg": {"knee_flexion_r": [-5.0, 60.0], "knee_flexion_l": [-5.0, 60.0]}}
    assert load_problem(PROBLEMS / "set1_com.yaml", both).symmetry == "sagittal"
    with pytest.raises(ProblemFileError, match="symmetry.*one of auto, sagittal, none"):
        load_problem(PROBLEMS / "set1_com.yaml", {"symmetry": "mirror"})
    with pytest.raises(ProblemFileError, match="symmetry.*sagittal"):
        load_problem(PROBLEMS.parent / "set1_com.yaml", {"symmetry": "sagittal"})


def test_the_half_nlp_read_on_the_whole_model_is_the_whole_nlp_at_the_mirrored_point():
    """The half OCP's default guess mirrored onto the whole OCP: the whole model's cost terms there are the half's
    (effort counted for both legs) to 1e-6, and every row of the whole NLP is its half row's copy or share
    (``row_map``) up to the left paths' fits: 2.0e-3 measured at the 8-interval optimum, limit 1e-2 of the largest
    row here."""
    from colloc_balance.problem.problem_file import load_problem
    from colloc_balance.solver.ipopt import solution_from_vectors
    from colloc_balance.solver.whole_model import _g_values, on_whole_model, row_map
    from colloc_balance.transcription.ocp import build_ocp

    problem = load_problem(PROBLEMS / "set1_com.yaml", {"mesh.convergence.enabled": False}).with_intervals(6)
    half_ocp = build_ocp(problem)
    assert half_ocp.half is not None and half_ocp.model.n_q == 10
    rng = np.random.default_rng(3)
    w = half_ocp.w0 * (1 + 0.01 * rng.normal(size=half_ocp.w0.size))  # off the standing guess a little
    sol = solution_from_vectors(half_ocp, problem, w, np.zeros(half_ocp.lbg.size), np.zeros(w.size))
    whole = on_whole_model(sol)
    assert whole.ocp.half is None and whole.ocp.model.n_q == 20 and whole.reduced is sol
    for k, v in sol.terms.items():
        assert whole.terms[k] == pytest.approx(v, rel=1e-6, abs=1e-9), k
    source, factor = row_map(half_ocp, whole.ocp, w)
    g_half, g_whole = _g_values(half_ocp, whole.ocp, w)
    assert (source >= 0).mean() > 0.95  # only the lateral pelvis rows vanish
    predicted = np.where(source >= 0, factor * g_half[np.maximum(source, 0)], 0.0)
    assert np.abs(g_whole - predicted).max() <= 1e-2 * np.abs(g_whole).max()
    np.testing.assert_allclose(whole.q, half_ocp.half.expand_q @ sol.q)


@pytest.mark.slow(seconds=120)
@pytest.mark.parametrize("case", ["set1_com", "set1_trunk"])
def test_the_half_optimum_is_an_optimum_of_the_whole_model_and_reads_on_it_symmetric(case):
    """The half model's optimum on 8 intervals (free excitations: the spline's knots are closer than that mesh),
    read on the whole model. One test per case, so that each optimum is solved once whichever worker runs it."""
    from colloc_balance.problem.problem_file import load_problem
    from colloc_balance.solver.solve import solve

    problem = load_problem(PROBLEMS / f"{case}.yaml", {"mesh.convergence.enabled": False,
                                                       "excitation.parameterisation": "mesh"})
    whole = solve(problem.with_intervals(8), print_level=0)
    assert whole.success, whole.status
    _meets_the_whole_models_kkt_conditions(whole)
    _reads_symmetric_with_its_feet_held(whole)


def _meets_the_whole_models_kkt_conditions(sol):
    """At the mirrored half optimum, with the half's multipliers mirrored, the whole NLP's Lagrangian gradient
    vanishes on the lateral pelvis variables (to rounding, 1e-9 of the objective's gradient) and on every other
    variable to the left paths' fits (measured 5e-5 of it on set1_com; limit 1e-3); the whole reading's cost is the
    half's to rounding."""
    from colloc_balance.solver.local_sensitivity import _derivative_functions, _sparse
    from colloc_balance.solver.whole_model import variable_map, whole_multipliers

    whole, half = sol, sol.reduced
    assert half is not None and half.ocp.half is not None and whole.ocp.half is None
    assert whole.objective == pytest.approx(half.objective, rel=1e-9)
    lam_g, lam_x = whole_multipliers(half, whole.ocp)
    grad_f, jac_g, _ = _derivative_functions(whole.ocp)
    p = whole.ocp.parameters()
    g = np.array(grad_f(whole.w, p)[1]).ravel()
    residual = g + _sparse(jac_g(whole.w, p)[1]).T @ lam_g + lam_x
    lateral = variable_map(half.ocp, whole.ocp)[0] < 0
    assert np.abs(residual[lateral]).max() <= 1e-9 * np.abs(g).max()
    assert np.abs(residual).max() <= 1e-3 * np.abs(g).max()
    # and the half's own KKT residual is Ipopt's (scaled tolerance 1e-6 on an objective scaled by 1e-4)
    gh = np.array(_derivative_functions(half.ocp)[0](half.w, p)[1]).ravel()
    rh = gh + _sparse(_derivative_functions(half.ocp)[1](half.w, p)[1]).T @ half.lam_g + half.lam_x
    assert np.abs(rh).max() <= 1e-5 * np.abs(gh).max()


def _reads_symmetric_with_its_feet_held(sol):
    """Read on the whole model: every left coordinate its right mate, the lateral pelvis coordinates 0, the feet
    reactions mirrored, and the feet constraints met as on the half (its residual rows are the right foot's twice)."""
    from colloc_balance.transcription.outcomes import peaks_3d

    whole, half = sol, sol.reduced
    coords = list(whole.ocp.model.coordinates)
    for c in ("pelvis_tz", "pelvis_list", "pelvis_rotation"):
        assert np.abs(whole.q[coords.index(c)]).max() == 0.0
    for c in (c for c in coords if c.endswith("_r")):
        np.testing.assert_array_equal(whole.q[coords.index(c)], whole.q[coords.index(c[:-2] + "_l")])
    p = peaks_3d(whole)
    assert p["com_lateral_cm"] < 1e-9 and p["hat_roll_deg"] < 1e-9
    assert p["constraint_residual_max"] == pytest.approx(0.5 * np.max(half.extra["constraint_residual"]), rel=1e-9)
    fy = {f.body: whole.extra[f"{f.body}_fy_N"] for f in whole.ocp.model.feet}
    np.testing.assert_allclose(fy["calcn_r"], fy["calcn_l"], rtol=1e-12)


def test_a_walk_across_the_halfs_limits_solves_every_point_on_the_whole_model():
    """A sensitivity walk whose values leave the symmetric half's conditions (the direction here) solves all its
    points on one NLP, the whole model's; a walk that keeps them stays on the half."""
    from colloc_balance.studies.sensitivity import plan

    across = plan(PROBLEMS / "set1_com.yaml", "perturbation.direction_deg", [0.0, 90.0])
    assert {pt.problem.symmetry for pt in across} == {"none"}
    along = plan(PROBLEMS / "set1_com.yaml", "weights.k_x", [10.0, 20.0])
    assert {pt.problem.symmetry for pt in along} == {"sagittal"}


@pytest.mark.slow(seconds=60)
def test_a_start_carried_onto_a_finer_3d_mesh_holds_every_points_own_rows():
    """The 3D controls hold the feet constraints' multipliers, so no explicit dynamics gives them: each carried
    point's controls solve its own equality rows by Newton's method instead (inverse dynamics, contraction, the
    constraints' accelerations, the root foot's balance). From a point 1 % off the standing guess on 6 intervals
    to 12: every row within 1e-6 (rows scaled by body weight x 10 cm, 1/s). Interpolated controls left them at up
    to 0.75 on a 50-interval 3D optimum carried to 100 (benchmarks/README.md); this test fails with them."""
    import casadi as ca

    from colloc_balance.problem.problem_file import load_problem
    from colloc_balance.solver.carry_over import carry_over
    from colloc_balance.solver.ipopt import solution_from_vectors
    from colloc_balance.transcription.ocp import build_ocp

    problem = load_problem(PROBLEMS / "set1_com.yaml", {"mesh.convergence.enabled": False}).with_intervals(6)
    ocp = build_ocp(problem)
    rng = np.random.default_rng(5)
    w = np.clip(ocp.w0 * (1 + 0.01 * rng.normal(size=ocp.w0.size)), ocp.lbw, ocp.ubw)
    sol = solution_from_vectors(ocp, problem, w, np.zeros(ocp.lbg.size), np.zeros(w.size))
    nodes = ocp.nodes
    finer = build_ocp(problem.with_nodes(np.sort(np.r_[nodes, 0.5 * (nodes[:-1] + nodes[1:])])))
    assert finer.model.is_3d and finer.half is not None
    start = carry_over(sol, finer)
    rows = ca.Function("eq", [finer.nlp["x"], finer.nlp["p"]], [finer.outputs(finer.nlp["x"], finer.nlp["p"])[6]])
    assert np.max(np.abs(np.array(rows(start.w, finer.parameters())))) < 1e-6
