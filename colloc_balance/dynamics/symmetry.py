"""The mirror symmetry of the 3D model: both feet held, identical legs, a platform moving along the sagittal axis.

Reflected in the sagittal (x-y) plane, z -> -z, gait2392 maps onto itself with every right body onto its left
mate at equal coordinate values (the left leg's coordinates are defined mirrored). A backward or forward platform
motion from a symmetric standing posture, with each left muscle's excitation equal to its right mate's, therefore
keeps the motion symmetric: pelvis_tz, pelvis_list and pelvis_rotation stay 0 and every left coordinate equals its
right mate. On that motion

- the inverse dynamics' rows of the three lateral pelvis coordinates vanish and each left leg row equals its
  right mate's, so the right leg's rows and the pelvis's sagittal rows are the whole set of equations;
- each left foot multiplier is its right mate's mirrored: force (x, y, -z), moment (a pseudo-vector: -x, -y, z),
  the locked joint's moment as it is; the same signs relate the two feet's constraint residuals.

``sagittal_half`` gives the maps between the full model's columns and the half's (pelvis tx, ty, tilt and the
right leg's seven coordinates; the right leg's 46 muscles; the right foot's seven multipliers) and the rows the
half keeps. The muscle paths are fitted per leg, so a left path differs from its mirrored right one (0.02 mm at
standing, up to 0.12 mm within 0.2 rad of it: a property of the shipped model file): the half model takes the
right leg's.
"""
from __future__ import annotations

from dataclasses import dataclass

import numpy as np

#: The pelvis coordinates the symmetric motion keeps, and those it holds at 0.
PELVIS_KEPT = ("pelvis_tx", "pelvis_ty", "pelvis_tilt")
PELVIS_LATERAL = ("pelvis_tz", "pelvis_list", "pelvis_rotation")
#: Signs that turn a right foot's constraint rows (force or position x, y, z; moment or orientation x, y, z)
#: into its left mate's under the reflection z -> -z; a locked joint's row keeps its sign.
FOOT_MIRROR = (1.0, 1.0, -1.0, -1.0, -1.0, 1.0)


@dataclass(frozen=True)
class SagittalHalf:
    """The half of a 3D model that a symmetric motion needs, and its maps to the full model's columns."""

    coordinates: tuple[str, ...]  # the half's coordinates: PELVIS_KEPT, then the right leg's
    muscles: tuple[str, ...]  # the right leg's muscles
    expand_q: np.ndarray  # n_q x n_q_half: full q (rad, m) = expand_q @ half q (the same for qd, qdd)
    expand_m: np.ndarray  # n_m x n_m_half: each right muscle's value for itself and for its left mate
    expand_lam: np.ndarray  # n_c x n_c_half: the right foot's multipliers, the left foot's mirrored
    kept_q_rows: np.ndarray  # the full model's coordinate rows (equations) the half keeps
    kept_m_rows: np.ndarray  # the full model's muscle rows the half keeps (the right leg's)
    kept_c_rows: np.ndarray  # the full model's constraint rows the half keeps (the right foot's)

    @property
    def n_q(self) -> int:
        return len(self.coordinates)

    @property
    def n_m(self) -> int:
        return len(self.muscles)


def _mate(name: str) -> str | None:
    return name[:-2] + "_l" if name.endswith("_r") else None


def sagittal_half(model) -> SagittalHalf:
    """The symmetric half of a 3D model with both feet held (``SagittalHalf``); ValueError, saying what is
    missing, for a model without the mirror structure (a sagittal model, a tree rooted at a foot, a right
    coordinate, muscle or foot without its left mate)."""
    if not model.is_3d:
        raise ValueError("the symmetric half model is for 3D models (a sagittal model is one lumped leg already)")
    if model.root != "platform":
        raise ValueError("the symmetric half model needs the pelvis-rooted tree (tree_root: none)")
    coords = list(model.coordinates)
    for c in PELVIS_KEPT + PELVIS_LATERAL:
        if c not in coords:
            raise ValueError(f"the symmetric half model needs the pelvis coordinate {c}")
    right = [c for c in coords if c.endswith("_r")]
    missing = [c for c in right if _mate(c) not in coords]
    if missing or len(right) * 2 + len(PELVIS_KEPT + PELVIS_LATERAL) != len(coords):
        raise ValueError(f"every leg coordinate needs its mate on the other side (unmatched: {missing or 'left'})")
    half_coords = list(PELVIS_KEPT) + right
    expand_q = np.zeros((len(coords), len(half_coords)))
    for j, c in enumerate(half_coords):
        expand_q[coords.index(c), j] = 1.0
        if _mate(c):
            expand_q[coords.index(_mate(c)), j] = 1.0

    names = [m.name for m in model.muscles]
    right_m = [n for n in names if n.endswith("_r")]
    unmatched = [n for n in right_m if _mate(n) not in names]
    if unmatched or 2 * len(right_m) != len(names):
        raise ValueError(f"every muscle needs its mate on the other leg (unmatched: {unmatched or 'left'})")
    expand_m = np.zeros((len(names), len(right_m)))
    for j, n in enumerate(right_m):
        expand_m[names.index(n), j] = expand_m[names.index(_mate(n)), j] = 1.0

    bodies = [f.body for f in model.feet]
    if len(bodies) != 2 or not bodies[0].endswith("_r") or bodies[1] != _mate(bodies[0]):
        raise ValueError(f"the symmetric half model needs a right foot and its left mate, in that order (found {bodies})")
    r_foot, l_foot = model.feet
    n_r = 6 + len(r_foot.locked_coordinates)
    if [_mate(c) for c in r_foot.locked_coordinates] != list(l_foot.locked_coordinates):
        raise ValueError("the two feet lock different joints")
    signs = np.array(FOOT_MIRROR + (1.0,) * len(r_foot.locked_coordinates))
    expand_lam = np.vstack([np.eye(n_r), np.diag(signs)])
    return SagittalHalf(coordinates=tuple(half_coords), muscles=tuple(right_m), expand_q=expand_q,
                        expand_m=expand_m, expand_lam=expand_lam,
                        kept_q_rows=np.array([coords.index(c) for c in half_coords]),
                        kept_m_rows=np.array([names.index(n) for n in right_m]),
                        kept_c_rows=np.arange(n_r))


def symmetry_obstacle(model, direction_deg: float, legs: str | None, feedback: bool, start_offset_rad: dict,
                      joint_bounds_rad: dict, force_band: bool, tree_root: str | None) -> str:
    """Why a problem's motion need not stay symmetric ("" when it does): the half model needs a 3D model with the
    pelvis-rooted tree and mirror-equal legs, a platform moving along the sagittal axis (direction 0 or 180 deg),
    identical excitations between legs, an open-loop control, and bounds and start offsets equal on both legs."""
    if not model.is_3d:
        return "the model is sagittal (one lumped leg)"
    if tree_root is not None:
        return f"the tree is rooted at {tree_root} (tree_root), not at the pelvis"
    if direction_deg not in (0.0, 180.0):
        return f"the platform moves at {direction_deg:g} deg, not along the sagittal axis (0 or 180 deg)"
    if legs != "identical":
        return "the legs' excitations are independent (excitation.legs)"
    if feedback:
        return "the control is a feedback law (its signals are defined on the whole model)"
    if force_band:
        return "support.vertical_force_band_N bounds the two feet's total force"
    for key, values in (("start_offset_deg", start_offset_rad), ("bounds.joints_deg", joint_bounds_rad)):
        bad = _asymmetric_entries(model, values)
        if bad:
            return f"{key} differs between the legs or moves the pelvis sideways ({', '.join(bad)})"
    try:
        sagittal_half(model)
    except ValueError as exc:
        return str(exc)
    bad = mirror_mismatches(model)
    return f"the model's legs are not mirror images ({', '.join(bad[:4])})" if bad else ""


def _asymmetric_entries(model, values: dict) -> list[str]:
    """Coordinates of ``values`` (name -> value) that break the mirror symmetry: a lateral pelvis coordinate, or a
    leg coordinate whose mate has another value (a missing mate means the model's own value, so it differs)."""
    bad = [c for c in values if c in PELVIS_LATERAL]
    for c, v in values.items():
        mate = _mate(c) if c.endswith("_r") else (c[:-2] + "_r" if c.endswith("_l") else None)
        if mate is not None and values.get(mate) != v:
            bad.append(c)
    return sorted(set(bad))


def mirror_mismatches(model, rel_tol: float = 1e-9) -> list[str]:
    """Right/left pairs whose constants differ (muscle parameters, joint ranges and defaults, body masses)."""
    def differ(a: float, b: float) -> bool:
        return abs(a - b) > rel_tol * max(1.0, abs(a), abs(b))

    out = []
    muscles = {m.name: m for m in model.muscles}
    for name, m in muscles.items():
        o = muscles.get(_mate(name)) if name.endswith("_r") else None
        if o is not None and any(differ(getattr(m, k), getattr(o, k)) for k in (
                "max_isometric_force_N", "optimal_fiber_length_m", "tendon_slack_length_m", "pennation_angle_rad",
                "max_contraction_velocity_lopt_per_s")):
            out.append(name)
    joints = {j.coordinate: j for j in model.joints}
    for c, j in joints.items():
        o = joints.get(_mate(c)) if c.endswith("_r") else None
        if o is not None and (differ(j.default_rad, o.default_rad)
                              or any(differ(x, y) for x, y in zip(j.range_rad, o.range_rad))):
            out.append(c)
    bodies = {b.name: b for b in model.bodies}
    for n, b in bodies.items():
        o = bodies.get(_mate(n)) if n.endswith("_r") else None
        if o is not None and differ(b.mass_kg, o.mass_kg):
            out.append(n)
    return out


def half_model(model, half: SagittalHalf):
    """The half as a ``Model``: the half's coordinates (their joints), the right leg's muscles and the right foot.
    Its bodies stay the whole body's (body weight and its scales unchanged); its dynamics are ``half_dynamics``,
    never the tree of these joints."""
    from dataclasses import replace

    joints = {j.coordinate: j for j in model.joints}
    muscles = {m.name: m for m in model.muscles}
    return replace(model, name=f"{model.name} (sagittal half)",
                   joints=tuple(joints[c] for c in half.coordinates),
                   muscles=tuple(muscles[n] for n in half.muscles), feet=(model.feet[0],))


def half_dynamics(dyn, half: SagittalHalf, model_h):
    """The half model's ``Dynamics``: the full model's Functions on the symmetric motion q = E q_h, projected with
    E^T (the mass matrix E^T M E, the generalised forces E^T tau: the equations of the symmetric motion by
    d'Alembert's principle). Muscle states and rates are the right leg's; the feet constraints are the symmetric sum
    E_lam^T phi(E q_h), whose Jacobian E_lam^T J E times the right foot's own multipliers is the projected reaction,
    so the half's multipliers are the right foot's wrench. Each muscle stands for its pair in the effort
    (``muscle_copies`` 2)."""
    import casadi as ca

    from colloc_balance.dynamics import constraints
    from colloc_balance.dynamics.system import Dynamics

    n_q, n_m, n_c = half.n_q, half.n_m, half.expand_lam.shape[1]
    e_q, e_m, e_lam = ca.DM(half.expand_q), ca.DM(half.expand_m), ca.DM(half.expand_lam)
    keep = [int(i) for i in half.kept_m_rows]
    q, qd, qdd = ca.SX.sym("q", n_q), ca.SX.sym("qd", n_q), ca.SX.sym("qdd", n_q)
    xp, vp, ap = ca.SX.sym("xp"), ca.SX.sym("vp"), ca.SX.sym("ap")
    a, ft, dft, e = (ca.SX.sym(n, n_m) for n in ("a", "ft_n", "dft_n", "e"))
    l_in, v_in, lam = ca.SX.sym("l_mt", n_m), ca.SX.sym("v_mt", n_m), ca.SX.sym("lam", n_c)
    fq, fqd, fqdd = e_q @ q, e_q @ qd, e_q @ qdd
    mirror = lambda v: e_m @ v  # noqa: E731  (each right muscle's value for its left mate too)
    args, names = [q, qd, qdd, xp, vp, ap], ["q", "qd", "qdd", "xp", "vp", "ap"]

    def fn(name, inputs, in_names, outputs, out_names):
        return ca.Function(name, inputs, outputs, in_names, out_names)

    pf, tau = dyn.inverse_dynamics(fq, fqd, fqdd, xp, vp, ap)
    l_mt, v_mt, _ = dyn.paths(fq, fqd)
    l_r, v_r = l_mt[keep], v_mt[keep]
    res, lmn, vmn = dyn.contraction(mirror(a), mirror(ft), mirror(dft), mirror(l_in), mirror(v_in))
    phi = e_lam.T @ dyn.constraints(fq)[0]
    planes = [dyn.sole_planes[0]]
    out = Dynamics(
        model_h,
        fn("inverse_dynamics", args, names, [pf, e_q.T @ tau], ["platform_force", "joint_moments"]),
        None, None,
        fn("com", args, names, list(dyn.com(fq, fqd, fqdd, xp, vp, ap)), ["position", "velocity", "acceleration"]),
        fn("hat", [q, qd], ["q", "qd"], list(dyn.hat(fq, fqd)), ["theta", "omega"]),
        fn("paths", [q, qd], ["q", "qd"], [l_r, v_r, -ca.jacobian(l_r, q).T], ["l_mt", "v_mt", "moment_arms"]),
        fn("contraction", [a, ft, dft, l_in, v_in], ["a", "ft_n", "dft_n", "l_mt", "v_mt"],
           [res[keep], lmn[keep], vmn[keep]], ["residual", "lm_n", "vm_n"]),
        fn("tendon_force_rate", [a, ft, l_in, v_in], ["a", "ft_n", "l_mt", "v_mt"],
           [dyn.tendon_force_rate(mirror(a), mirror(ft), mirror(l_in), mirror(v_in))[keep]], ["dft_n"]),
        fn("rigid_tendon_force", [a, l_in, v_in], ["a", "l_mt", "v_mt"],
           [dyn.rigid_tendon_force(mirror(a), mirror(l_in), mirror(v_in))[keep]], ["ft_n"]),
        fn("muscle_moments", [q, ft], ["q", "ft_n"], [e_q.T @ dyn.muscle_moments(fq, mirror(ft))],
           ["joint_moments"]),
        fn("passive", [q, qd], ["q", "qd"], [e_q.T @ dyn.passive(fq, fqd)], ["joint_moments"]),
        fn("activation_rate", [e, a], ["e", "a"], [dyn.activation_rate(mirror(e), mirror(a))[keep]], ["adot"]),
        fn("energy", [q, qd, xp, vp], ["q", "qd", "xp", "vp"], list(dyn.energy(fq, fqd, xp, vp)),
           ["kinetic", "potential"]),
        fn("origins", [q, xp], ["q", "xp"], [dyn.origins(fq, xp)], ["origins"]),
        dyn.max_forces_N[keep],
        constraints=fn("constraints", [q], ["q"], [phi, ca.jacobian(phi, q)], ["phi", "J"]),
        constraint_bias=fn("constraint_bias", [q, qd], ["q", "qd"], [e_lam.T @ dyn.constraint_bias(fq, fqd)],
                           ["dJ_qd"]),
        constraint_acceleration=fn("constraint_acceleration", args[:3], names[:3],
                                   [e_lam.T @ dyn.constraint_acceleration(fq, fqd, fqdd)], ["residual"]),
        foot_support=fn("foot_support", [lam], ["lam"], [constraints.support_margins(model_h, planes, lam)],
                        ["margins"]),
        foot_cop=fn("foot_cop", [lam], ["lam"], [constraints.centers_of_pressure(model_h, planes, lam)], ["cop"]),
        hat_pitch_roll=fn("hat_pitch_roll", [q], ["q"], [dyn.hat_pitch_roll(fq)], ["pitch_roll"]),
        sole_planes=planes, muscle_copies=2)
    return out
