"""The same model as a tree rooted at one foot: fewer coordinates, fewer constraint rows, the same mechanics.

A 3D model holds both feet on the platform with kinematic constraints on a floating pelvis: 6 pelvis coordinates
and 6 constraint rows per foot (plus one per locked coordinate) at every collocation point, and the floating base
couples every coordinate in the inverse dynamics. With the feet held, the same mechanics has fewer unknowns: a
locked coordinate is a weld (``welded``: its child body lumped into its parent), and one foot can be the root of
the tree (``rooted_at``), welded to the platform in its standing pose, the pelvis reached through the reversed
joints of that leg. The other foot stays a constraint (the closed loop).
"""
from __future__ import annotations

from dataclasses import replace

import numpy as np

from colloc_balance.model.model import Body, Model, Muscle


def _fixed_path(muscle: Muscle, coordinate: str, value: float) -> Muscle:
    """``muscle`` with one of its path coordinates held at ``value`` (rad): each monomial's power of it becomes a
    factor of its coefficient, equal monomials merged."""
    if coordinate not in muscle.coordinates:
        return muscle
    k = muscle.coordinates.index(coordinate)
    merged: dict[tuple[int, ...], float] = {}
    for e, c in zip(muscle.path.exponents, muscle.path.coefficients_m):
        rest = tuple(e[:k]) + tuple(e[k + 1:])
        merged[rest] = merged.get(rest, 0.0) + c * value ** e[k]
    path = replace(muscle.path, exponents=tuple(merged), coefficients_m=tuple(merged.values()))
    return replace(muscle, coordinates=muscle.coordinates[:k] + muscle.coordinates[k + 1:], path=path)


def _inertia(b: Body) -> np.ndarray:
    ixx, iyy, izz, ixy, ixz, iyz = b.inertia_kg_m2
    return np.array([[ixx, ixy, ixz], [ixy, iyy, iyz], [ixz, iyz, izz]])


def _shift(mass: float, d: np.ndarray) -> np.ndarray:
    """Parallel-axis term of a point mass at offset ``d`` (m) from the reference point (kg m^2)."""
    return mass * (float(d @ d) * np.eye(3) - np.outer(d, d))


def lumped(parent: Body, child: Body, rotation: np.ndarray, origin: np.ndarray) -> Body:
    """One rigid body of ``parent`` and ``child``, the child's frame at ``origin`` (m) and ``rotation`` in the
    parent's: total mass, combined CoM and inertia about it, in the parent's frame."""
    m1, m2 = parent.mass_kg, child.mass_kg
    c1 = np.asarray(parent.com_m, float)
    c2 = origin + rotation @ np.asarray(child.com_m, float)
    m = m1 + m2
    c = (m1 * c1 + m2 * c2) / m
    inertia = _inertia(parent) + _shift(m1, c1 - c) + rotation @ _inertia(child) @ rotation.T + _shift(m2, c2 - c)
    return replace(parent, mass_kg=m, com_m=tuple(float(v) for v in c),
                   inertia_kg_m2=tuple(float(inertia[i, j]) for i, j in ((0, 0), (1, 1), (2, 2), (0, 1), (0, 2), (1, 2))),
                   lumped_from=parent.lumped_from + (child.name,) + child.lumped_from)


def _fixed_transform(joint, value: float) -> tuple[np.ndarray, np.ndarray]:
    """(rotation, origin) of a joint's child in its parent at coordinate ``value``."""
    import casadi as ca

    from colloc_balance.dynamics.multibody import joint_transform

    r, p = joint_transform(joint, ca.SX(value))
    return np.array(ca.DM(ca.evalf(r))), np.array(ca.DM(ca.evalf(p))).ravel()


def welded(model: Model, coordinates: tuple[str, ...]) -> Model:
    """The model with the leaf joints of ``coordinates`` held at their default values: each child body is lumped
    into its parent, the coordinate leaves the model with its passive moment and feet locks, and muscle paths are
    evaluated at the held value."""
    index = {c: i for i, c in enumerate(model.coordinates)}
    bodies = {b.name: b for b in model.bodies}
    drop: set[int] = set()
    muscles = list(model.muscles)
    for c in coordinates:
        if c not in index:
            raise ValueError(f"{model.file}: cannot weld '{c}': not a coordinate of the model")
        j = model.joints[index[c]]
        if any(o.parent == j.child for o in model.joints) or j.child not in bodies or j.parent not in bodies:
            raise ValueError(f"{model.file}: cannot weld '{c}': its joint must join two bodies, the child a leaf")
        rot, org = _fixed_transform(j, j.default_rad)
        bodies[j.parent] = lumped(bodies[j.parent], bodies.pop(j.child), rot, org)
        muscles = [_fixed_path(m, c, j.default_rad) for m in muscles]
        drop.add(index[c])
    names = {model.coordinates[i] for i in drop}
    return replace(
        model, joints=tuple(j for i, j in enumerate(model.joints) if i not in drop),
        welded_joints=model.welded_joints + tuple(model.joints[i] for i in sorted(drop)),
        bodies=tuple(bodies[b.name] for b in model.bodies if b.name in bodies), muscles=tuple(muscles),
        passive_moments=tuple(p for p in model.passive_moments if p.coordinate not in names),
        feet=tuple(replace(f, locked_coordinates=tuple(c for c in f.locked_coordinates if c not in names))
                   for f in model.feet))


def base_chain(model: Model) -> list[int]:
    """Indices of the joints from the root to the first body with mass (a floating base: sliders and revolutes
    through massless frames)."""
    bodies = {b.name for b in model.bodies}
    chain, at = [], model.root
    while at not in bodies:
        nxt = [i for i, j in enumerate(model.joints) if j.parent == at]
        if len(nxt) != 1:
            raise ValueError(f"{model.file}: the root '{model.root}' does not lead to one body through one chain")
        chain.append(nxt[0])
        at = model.joints[nxt[0]].child
    return chain


def rooted_at(model: Model, body: str) -> Model:
    """The model with ``body`` (a foot) as the root, welded to the platform in its pose at the default posture:
    the floating base (``base_chain``) leaves the model, the joints from ``body`` up to the base body are
    traversed backwards, the others as before. ``body`` stays in ``feet``: its pose is held by construction (no
    constraint rows), its multipliers are the platform's wrench on it, given by the whole body's balance
    (``constraints.balance``). Its locked coordinates must be welded first (``welded``)."""
    import casadi as ca

    from colloc_balance.dynamics.multibody import forward_kinematics

    if body not in {b.name for b in model.bodies}:
        raise ValueError(f"{model.file}: cannot root the model at '{body}': not one of its bodies")
    if any(f.body == body and f.locked_coordinates for f in model.feet):
        raise ValueError(f"{model.file}: weld the locked coordinates of '{body}' before rooting the model there")
    chain = base_chain(model)
    base = model.joints[chain[-1]].child
    up: list[int] = []  # joints from ``body`` up to the base body
    at = body
    while at != base:
        i = next((i for i, j in enumerate(model.joints) if j.child == at), None)
        if i is None or i in chain:
            raise ValueError(f"{model.file}: '{body}' is not below the base body '{base}'")
        up.append(i)
        at = model.joints[i].parent
    q = ca.SX.sym("q", model.n_q)
    rot, org, _, _ = forward_kinematics(model, q, ca.SX.zeros(model.n_q), ca.SX(0))
    pose = ca.Function("pose", [q], [rot[body], org[body]])
    r0, p0 = (np.array(v) for v in pose(model.default_posture_rad()))
    rest = [i for i in range(model.n_q) if i not in chain and i not in up]
    joints = tuple(replace(model.joints[i], reversed=True) for i in up) + tuple(model.joints[i] for i in rest)
    return replace(model, root=body, root_offset_m=tuple(float(v) for v in p0.ravel()),
                   root_rotation=tuple(float(v) for v in r0.ravel()), joints=joints,
                   base_joints=tuple(model.joints[i] for i in chain), base_offset_m=model.root_offset_m,
                   base_body=base,
                   frames=tuple(f for f in model.frames if f not in {model.joints[i].child for i in chain}
                                and f != model.root),
                   feet=tuple(sorted(model.feet, key=lambda f: f.body != body)))  # the root foot's multipliers first


def removed_coordinates(model: Model, body: str) -> list[str]:
    """The coordinates that rooting ``model`` at the foot ``body`` removes: the floating base and the feet's locked
    coordinates."""
    return [model.joints[i].coordinate for i in base_chain(model)] + [c for f in model.feet
                                                                      for c in f.locked_coordinates]


def rooted_at_foot(model: Model, body: str) -> Model:
    """``model`` with every foot's locked coordinates welded and the tree rooted at the foot ``body``."""
    return rooted_at(welded(model, tuple(c for f in model.feet for c in f.locked_coordinates)), body)


def removed_coordinate_values(model: Model, q: np.ndarray) -> dict[str, np.ndarray]:
    """Values (rad | m, one per sample; translations relative to the platform) of the coordinates that welding and
    re-rooting removed, for postures ``q`` (n_q x samples): the floating base's from the base body's pose (the base
    chain's kinematics solved for them by Newton, from the previous sample), the welded ones at their held value."""
    import casadi as ca

    from colloc_balance.dynamics.constraints import _vee_skew
    from colloc_balance.dynamics.multibody import forward_kinematics, joint_transform

    q = np.asarray(q, float).reshape(model.n_q, -1)
    out = {j.coordinate: np.full(q.shape[1], j.default_rad) for j in model.welded_joints}
    if not model.base_joints:
        return out
    qs = ca.SX.sym("q", model.n_q)
    rot, org, _, _ = forward_kinematics(model, qs, ca.SX.zeros(model.n_q), ca.SX(0))
    pose = ca.Function("base_pose", [qs], [ca.vec(rot[model.base_body]), org[model.base_body]])
    c = ca.SX.sym("c", len(model.base_joints))
    r, o = ca.SX.eye(3), ca.SX(list(model.base_offset_m))
    for k, j in enumerate(model.base_joints):
        r_rel, p_rel = joint_transform(j, c[k])
        o = o + r @ p_rel
        r = r @ r_rel
    r_goal, o_goal = ca.SX.sym("r", 9), ca.SX.sym("o", 3)
    residual = ca.vertcat(o - o_goal, _vee_skew(r @ ca.reshape(r_goal, 3, 3).T))  # as the feet constraints
    solve = ca.rootfinder("base", "newton", ca.Function("g", [c, r_goal, o_goal], [residual]), {"abstol": 1e-12})
    guess = np.array([j.default_rad for j in model.base_joints])
    values = np.zeros((len(guess), q.shape[1]))
    for k in range(q.shape[1]):
        guess = np.array(solve(guess, *pose(q[:, k]))).ravel()
        values[:, k] = guess
    out.update({j.coordinate: values[i] for i, j in enumerate(model.base_joints)})
    return out
