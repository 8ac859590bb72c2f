"""The 3D model rooted at one foot: the same bodies in the same places, the same energies, fewer coordinates."""
from __future__ import annotations

import casadi as ca
import numpy as np
import pytest

from colloc_balance.dynamics import multibody
from colloc_balance.dynamics.constraints import _vee_skew
from colloc_balance.dynamics.reroot import lumped, rooted_at, welded
from colloc_balance.model.model import Body
from colloc_balance.model.schema import load_model

from conftest import ROOT

MODEL_3D = ROOT / "models" / "gait2392_3d.yaml"
LOCKS = ("mtp_angle_r", "mtp_angle_l")


@pytest.fixture(scope="module")
def models():
    free = load_model(MODEL_3D)
    held = welded(free, LOCKS)
    return free, held, rooted_at(held, "calcn_r")


def _kinematics(model):
    s = multibody.tree_symbols(model)
    names = [b.name for b in model.bodies]
    ke, pe = multibody.kinetic_energy(model, s), multibody.potential_energy(model, s)
    outs = [ca.horzcat(*[s.origins[n] for n in names]), ca.horzcat(*[s.rotations[n] for n in names]),
            ca.horzcat(*[s.omegas[n] for n in names]), ke, pe]
    still = [ca.substitute(o, ca.vertcat(s.xp, s.vp), ca.SX.zeros(2)) for o in outs]  # platform at rest at 0
    return ca.Function("k", [s.q, s.qd], still), names


def test_lumping_keeps_mass_centre_and_inertia_about_any_point():
    """Two point-like bodies lumped: total mass, the combined CoM, and the inertia about it (parallel axes)."""
    a = Body("a", 2.0, (0.0, 0.0, 0.0), (1.0, 1.0, 1.0, 0.0, 0.0, 0.0))
    b = Body("b", 1.0, (0.1, 0.0, 0.0), (0.5, 0.5, 0.5, 0.0, 0.0, 0.0))
    rot = np.array([[0.0, -1.0, 0.0], [1.0, 0.0, 0.0], [0.0, 0.0, 1.0]])  # 90 deg about z
    out = lumped(a, b, rot, np.array([0.3, 0.0, 0.0]))
    assert out.mass_kg == 3.0
    c_b = np.array([0.3, 0.1, 0.0])  # b's CoM in a's frame
    assert np.allclose(out.com_m, (2.0 * np.zeros(3) + 1.0 * c_b) / 3.0)
    # about the combined CoM: each body's own inertia plus m d^2 (a's Izz, b's Izz rotated is its Izz)
    c = np.asarray(out.com_m)
    izz = 1.0 + 2.0 * (c[0] ** 2 + c[1] ** 2) + 0.5 + 1.0 * ((c_b - c)[0] ** 2 + (c_b - c)[1] ** 2)
    assert out.inertia_kg_m2[2] == pytest.approx(izz, rel=1e-12)
    assert out.lumped_from == ("b",)


def test_welding_the_locked_toes_keeps_the_mass_its_centre_and_the_muscle_lengths(models):
    free, held, _ = models
    assert held.n_q == 18 and "toes_r" not in {b.name for b in held.bodies}
    assert held.total_mass_kg == pytest.approx(free.total_mass_kg, rel=1e-14)
    assert all(not f.locked_coordinates for f in held.feet)
    q_free = np.array(free.default_posture_rad()) + 0.05 * np.sin(np.arange(free.n_q))
    for c in LOCKS:  # the locked coordinates at their held value
        q_free[free.coordinates.index(c)] = free.joints[free.coordinates.index(c)].default_rad
    q_held = np.array([q_free[free.coordinates.index(c)] for c in held.coordinates])
    com = []
    for model, q in ((free, q_free), (held, q_held)):
        s = multibody.tree_symbols(model)
        com.append(np.array(ca.Function("c", [s.q, s.xp], [multibody.center_of_mass(model, s)])(q, 0.0)).ravel())
    assert np.allclose(com[0], com[1], atol=1e-12)
    # a muscle crossing the mtp joint: its path polynomial at the held value is the original's
    m_free = next(m for m in free.muscles if "mtp_angle_r" in m.coordinates)
    m_held = next(m for m in held.muscles if m.name == m_free.name)
    x = {c: q_free[free.coordinates.index(c)] for c in m_free.coordinates}
    length = [sum(c * np.prod([x[n] ** e for n, e in zip(m.coordinates, ex)])
                  for ex, c in zip(m.path.exponents, m.path.coefficients_m)) for m in (m_free, m_held)]
    assert length[1] == pytest.approx(length[0], rel=1e-13)


def test_the_tree_rooted_at_the_right_foot_puts_every_body_where_the_floating_base_does(models):
    """For any posture of the 12 joint coordinates, the 6 pelvis coordinates that put the right foot in its
    standing pose make the floating-base model's bodies coincide with the rooted model's, with the same angular
    velocities, kinetic and potential energy for the matching speeds (so the same mass matrix and gravity on the
    constraint manifold)."""
    _, held, rooted = models
    assert rooted.n_q == 12 and [f.body for f in rooted.feet] == ["calcn_r", "calcn_l"] and rooted.root == "calcn_r"
    k_held, names = _kinematics(held)
    k_root, names_root = _kinematics(rooted)
    assert sorted(names) == sorted(names_root)
    rng = np.random.default_rng(3)
    for _ in range(3):
        q_r = np.array(rooted.default_posture_rad()) + rng.uniform(-0.15, 0.15, rooted.n_q)
        qd_r = rng.uniform(-1.0, 1.0, rooted.n_q)
        q_w, qd_w, _ = _consistent_state(held, rooted, q_r, qd_r)
        a = [np.array(v) for v in k_held(q_w, qd_w)]
        b = [np.array(v) for v in k_root(q_r, qd_r)]
        order = [names_root.index(n) for n in names]
        for x, y, cols in ((a[0], b[0], order), (a[2], b[2], order)):
            assert np.allclose(x, y[:, cols], atol=1e-10)
        rots_b = np.hstack([b[1][:, 3 * k:3 * k + 3] for k in order])
        assert np.allclose(a[1], rots_b, atol=1e-10)
        assert a[3].item() == pytest.approx(b[3].item(), rel=1e-10)
        assert a[4].item() == pytest.approx(b[4].item(), rel=1e-10)


def _consistent_state(held, rooted, q_r, qd_r):
    """(q, qd) of the floating-base model that put its right foot in the rooted model's root pose at rest, for the
    rooted model's joint coordinates and speeds."""
    s = multibody.tree_symbols(held)
    r0, p0 = np.array(rooted.root_rotation).reshape(3, 3), np.array(rooted.root_offset_m)
    rot, org = s.rotations["calcn_r"], s.origins["calcn_r"]
    foot = ca.substitute(ca.vertcat(org - ca.DM(p0), _vee_skew(rot @ ca.DM(r0).T)), s.xp, 0)
    pelvis = [i for i, c in enumerate(held.coordinates) if c.startswith("pelvis")]
    legs = [held.coordinates.index(c) for c in rooted.coordinates]
    qp = ca.SX.sym("qp", 6)
    q_full = ca.SX.zeros(held.n_q)
    for k, i in enumerate(pelvis):
        q_full[i] = qp[k]
    for k, i in enumerate(legs):
        q_full[i] = q_r[k]
    f = ca.Function("f", [qp], [ca.substitute(foot, s.q, q_full)])
    q_w = np.array(ca.Function("q", [qp], [q_full])(
        ca.rootfinder("pel", "newton", f, {"abstol": 1e-14})(np.array(held.default_posture_rad())[pelvis]))).ravel()
    jac = np.array(ca.Function("J", [s.q], [ca.jacobian(foot, s.q)])(q_w))
    qd_w = np.zeros(held.n_q)
    qd_w[legs] = qd_r
    qd_w[pelvis] = np.linalg.solve(jac[:, pelvis], -jac[:, legs] @ qd_r)
    return q_w, qd_w, legs


def test_the_rooted_model_moves_as_the_floating_base_does_under_the_same_joint_moments(models):
    """Constrained forward dynamics, [M -J^T; J 0][qdd; lambda] = [tau - bias; -dJ/dt qd], on both trees at a state
    with both feet held, moving, under the same joint moments: the same joint accelerations, the same left-foot
    reaction, and the right foot's platform wrench (the floating base's multipliers) equal to what the rooted
    model's whole-body balance leaves for its root."""
    from colloc_balance.dynamics.system import build_dynamics, mass_matrix_and_bias

    _, held, rooted = models
    rng = np.random.default_rng(5)
    dyn_r = build_dynamics(rooted)
    # the right leg's posture and speeds drawn; the left leg's those that keep its foot where it stands
    left = [i for i, c in enumerate(rooted.coordinates) if c.endswith("_l")]
    right = [i for i in range(rooted.n_q) if i not in left]
    q_r = np.array(rooted.default_posture_rad()) + rng.uniform(-0.05, 0.05, rooted.n_q)
    for side in "rl":  # knees bent (the default knee is straight, where the left leg could not reach its foot)
        q_r[rooted.coordinates.index(f"knee_flexion_{side}")] = 0.3
    x = ca.SX.sym("x", len(left))
    q_sym = ca.SX(q_r)
    for k, i in enumerate(left):
        q_sym[i] = x[k]
    q_left = ca.rootfinder("legs", "newton", ca.Function("phi", [x], [dyn_r.constraints(q_sym)[0]]),
                           {"abstol": 1e-13})(q_r[left])
    q_r[left] = np.array(q_left).ravel()
    jac = np.array(dyn_r.constraints(q_r)[1])
    qd_r = np.zeros(rooted.n_q)
    qd_r[right] = rng.uniform(-0.5, 0.5, len(right))
    qd_r[left] = np.linalg.solve(jac[:, left], -jac[:, right] @ qd_r[right])
    tau_r = rng.uniform(-20.0, 20.0, rooted.n_q)  # joint moments (N m)
    q_w, qd_w, legs = _consistent_state(held, rooted, q_r, qd_r)
    tau_w = np.zeros(held.n_q)
    tau_w[legs] = tau_r
    out = {}
    for name, model, q, qd, tau in (("free", held, q_w, qd_w, tau_w), ("root", rooted, q_r, qd_r, tau_r)):
        dyn = build_dynamics(model)
        mass_fn, bias_fn = mass_matrix_and_bias(dyn)
        mass, bias = np.array(mass_fn(q)), np.array(bias_fn(q, qd, 0.0, 0.0, 0.0)).ravel()
        phi, jac = (np.array(v) for v in dyn.constraints(q))
        assert np.max(np.abs(phi)) < 1e-10  # both feet where they stand
        dj = np.array(dyn.constraint_bias(q, qd)).ravel()
        n = jac.shape[0]
        kkt = np.block([[mass, -jac.T], [jac, np.zeros((n, n))]])
        z = np.linalg.solve(kkt, np.r_[tau - bias, -dj])
        out[name] = (z[:model.n_q], z[model.n_q:], dyn)
    qdd_free, lam_free, _ = out["free"]
    qdd_root, lam_left, dyn_root = out["root"]
    assert np.allclose(qdd_free[legs], qdd_root, atol=1e-8 * max(1.0, np.abs(qdd_root).max()))
    assert np.allclose(lam_free[6:12], lam_left, atol=1e-7 * np.abs(lam_free).max())  # the left foot (held)
    root_wrench = np.array(dyn_root.balance(q_r, qd_r, qdd_root, 0, 0, 0, np.r_[np.zeros(6), lam_left])).ravel()
    assert np.allclose(root_wrench, lam_free[:6], atol=1e-7 * np.abs(lam_free).max())  # the right foot (the root)


def test_the_removed_coordinates_are_recovered_from_the_rooted_posture(models):
    """The floating base's six coordinates follow from the pelvis pose of the rooted model (what the motion files
    write), equal to those that hold the right foot in the floating-base model; welded ones at their held value."""
    from colloc_balance.dynamics.reroot import removed_coordinate_values

    free, held, rooted = models
    assert rooted.welded_joints == held.welded_joints and [j.coordinate for j in held.welded_joints] == list(LOCKS)
    assert [j.coordinate for j in rooted.base_joints] == [c for c in held.coordinates if c.startswith("pelvis")]
    q_r = np.array(rooted.default_posture_rad()) + 0.05 * np.cos(np.arange(rooted.n_q))
    q_w, _, _ = _consistent_state(held, rooted, q_r, np.zeros(rooted.n_q))
    values = removed_coordinate_values(rooted, np.c_[q_r, q_r])
    for i, c in enumerate(held.coordinates):
        if c.startswith("pelvis"):
            assert np.allclose(values[c], q_w[i], atol=1e-10), c
    for c in LOCKS:
        assert np.all(values[c] == free.joints[free.coordinates.index(c)].default_rad)


@pytest.mark.parametrize("problem, value, says", [
    ("set1_com.yaml", "calcn_r", "only a 3D model's tree can be re-rooted"),
    ("3d/set1_com.yaml", "pelvis", "one of the 3D model's feet"),
])
def test_tree_root_names_a_foot_of_a_3d_model(problem, value, says):
    from colloc_balance.problem.problem_file import load_problem
    from colloc_balance.problem.sections import ProblemFileError

    with pytest.raises(ProblemFileError, match="tree_root") as err:
        load_problem(ROOT / "problems" / problem, {"tree_root": value})
    assert says in str(err.value)


def test_tree_root_refuses_what_the_rooted_tree_cannot_carry():
    from colloc_balance.problem.problem_file import load_problem
    from colloc_balance.problem.sections import ProblemFileError
    from colloc_balance.transcription.ocp import problem_model

    base = ROOT / "problems" / "3d" / "set1_com.yaml"
    with pytest.raises(ProblemFileError, match="start_offset_deg"):  # the pelvis is no coordinate any more
        load_problem(base, {"tree_root": "calcn_r", "start_offset_deg": {"pelvis_tilt": 2.0}})
    p = load_problem(base, {"tree_root": "calcn_r"})
    assert p.tree_root == "calcn_r" and p.config_hash() != load_problem(base).config_hash()
    model = problem_model(p)
    assert model.root == "calcn_r" and model.n_q == 12 and [f.body for f in model.feet] == ["calcn_r", "calcn_l"]


def test_the_rooted_collocation_problem_holds_quiet_standing_at_its_first_point():
    """The transcription of a rooted 3D problem: 12 coordinates per point (states 2 x 12 + 2 x 92, controls 92 tendon
    rates, 12 multipliers of both feet, 12 accelerations), and at the first point the standing guess satisfies every
    dynamics row (joint moments, contraction, the left foot's constraint, the whole body's balance)."""
    from colloc_balance.problem.problem_file import load_problem
    from colloc_balance.transcription.ocp import build_ocp

    p = load_problem(ROOT / "problems" / "3d" / "set1_com.yaml", {"tree_root": "calcn_r", "mesh.intervals": 4})
    ocp = build_ocp(p)
    assert (ocp.layout.n_x, ocp.layout.n_u) == (2 * 12 + 2 * 92, 92 + 12 + 12)
    eq = np.array(ocp.outputs(w=ocp.w0, p=ocp.parameters())["eq"])
    assert eq.shape[0] == 12 + 92 + 6 + 6  # joint moments, contraction, left-foot constraint, balance
    assert np.max(np.abs(eq[:, 0])) < 1e-6  # scaled rows (body weight x 10 cm; body weight)
    assert np.max(np.abs(eq[-6:, 0])) < 1e-8
