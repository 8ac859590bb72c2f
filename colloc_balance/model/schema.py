"""Model file format (YAML) and its validating loader.

Everything in a model file is SI: metres, kilograms, seconds, radians, newtons.
The key names carry the unit (``mass_kg``, ``range_rad``...).  The format is
documented in ``models/FORMAT.md``; this module is its executable definition.

A model is a kinematic tree rooted at one body, or at a massless frame, that moves with the
platform. Every joint has one coordinate: ``revolute`` (optional coupled translation as a
polynomial of the coordinate) or ``slider``; a joint of several coordinates (OpenSim's
CustomJoint: a free pelvis, a 3-DoF hip) is a chain of such joints through massless ``frames``.
A 3D model lists ``feet``: bodies held on the platform by kinematic constraints.

Every validation error names the file, the key path, what was found and what
was expected (``ModelFileError``).
"""
from __future__ import annotations

import math
from pathlib import Path
from typing import Any

import yaml

from colloc_balance.model.digest import text_digest
from colloc_balance.model.model import (JOINT_TYPES, Body, Contact, Foot, Joint, Model, Muscle, MuscleModelParameters,
                                       PassiveMoment, PathPolynomial, Polynomial1D)
from colloc_balance.reader import FileKeyError, Reader, safe_load

FORMAT_ID = "colloc_balance.model/1"


class ModelFileError(FileKeyError):
    """A model file is malformed: the message names file, key, found and expected."""


# ---------------------------------------------------------------- validation helpers
def _read_body(r: Reader, d: Any, path: str) -> Body:
    d = r.mapping(d, path)
    name = r.string(d, "name", path)
    inertia = r.vector(d, "inertia_kg_m2", path, 6)
    if min(inertia[:3]) <= 0:
        raise r.err(f"{path}.inertia_kg_m2", list(inertia), "positive principal moments Ixx, Iyy, Izz")
    return Body(
        name=name,
        mass_kg=r.number(d, "mass_kg", path, lo=0.0, strict_lo=True),
        com_m=r.vector(d, "com_m", path, 3),
        inertia_kg_m2=inertia,
        lumped_from=tuple(d.get("lumped_from", ())),
    )


def _read_translation(r: Reader, d: Any, path: str):
    if d is None:
        return None
    d = r.mapping(d, path)
    polys = []
    for ax in ("x", "y", "z"):
        coeffs = r.number_list(r.get(d, ax, path), f"{path}.{ax}")
        polys.append(Polynomial1D(coeffs))
    return tuple(polys)


def _read_joint(r: Reader, d: Any, path: str, body_names: set[str]) -> Joint:
    """A joint entry; ``body_names`` holds the bodies, the frames and the root."""
    d = r.mapping(d, path)
    jtype = r.string(d, "type", path)
    if jtype not in JOINT_TYPES:
        raise r.err(f"{path}.type", jtype, f"one of {list(JOINT_TYPES)}")
    for k in ("parent", "child"):
        if r.string(d, k, path) not in body_names:
            raise r.err(f"{path}.{k}", d[k], f"the name of a body or frame ({sorted(body_names)})")
    axis = r.vector(d, "axis", path, 3)
    norm = math.sqrt(sum(a * a for a in axis))
    if abs(norm - 1.0) > 1e-6:
        raise r.err(f"{path}.axis", list(axis), "a unit vector")
    unit = "rad" if jtype == "revolute" else "m"
    rng = r.vector(d, f"range_{unit}", path, 2)
    if rng[0] >= rng[1]:
        raise r.err(f"{path}.range_{unit}", list(rng), "[lower, upper] with lower < upper")
    default = r.number(d, f"default_{unit}", path)
    if not rng[0] <= default <= rng[1]:
        raise r.err(f"{path}.default_{unit}", default, f"a value inside range_{unit} {list(rng)}")
    tr = d.get("translation_m")
    if tr is not None and jtype != "revolute":
        raise r.err(f"{path}.translation_m", tr, "no coupled translation on a slider (its coordinate is one)")
    return Joint(
        name=r.string(d, "name", path),
        type=jtype,
        parent=d["parent"],
        child=d["child"],
        coordinate=r.string(d, "coordinate", path),
        axis=axis,
        parent_offset_m=r.vector(d, "parent_offset_m", path, 3),
        child_offset_m=r.vector(d, "child_offset_m", path, 3),
        range_rad=rng,
        default_rad=default,
        translation_m=_read_translation(r, tr, f"{path}.translation_m"),
        translation_fit_max_error_mm=d.get("translation_fit_max_error_mm"),
        opensim_coordinate=d.get("opensim_coordinate"),
        opensim_sign=float(d.get("opensim_sign", 1.0)),
    )


def _read_path(r: Reader, d: Any, path: str, n_coords: int) -> PathPolynomial:
    d = r.mapping(d, path)
    exps = r.get(d, "exponents", path)
    coeffs = r.number_list(r.get(d, "coefficients_m", path), f"{path}.coefficients_m")
    if not isinstance(exps, list) or len(exps) != len(coeffs):
        raise r.err(f"{path}.exponents", exps, f"a list of {len(coeffs)} exponent lists (one per coefficient)")
    out = []
    for i, e in enumerate(exps):
        if (not isinstance(e, list) or len(e) != n_coords
                or any(isinstance(x, bool) or not isinstance(x, int) or x < 0 for x in e)):
            raise r.err(f"{path}.exponents[{i}]", e,
                        f"a list of {n_coords} non-negative integers (one per spanned coordinate)")
        out.append(tuple(e))
    return PathPolynomial(
        exponents=tuple(out),
        coefficients_m=coeffs,
        rms_length_error_mm=r.number(d, "rms_length_error_mm", path, lo=0.0),
        max_length_error_mm=r.number(d, "max_length_error_mm", path, lo=0.0),
        rms_moment_arm_error_mm=r.number(d, "rms_moment_arm_error_mm", path, lo=0.0),
        max_moment_arm_error_mm=r.number(d, "max_moment_arm_error_mm", path, lo=0.0),
    )


def _read_muscle(r: Reader, d: Any, path: str, coords: set[str]) -> Muscle:
    d = r.mapping(d, path)
    spanned = r.get(d, "coordinates", path)
    if not isinstance(spanned, list) or any(c not in coords for c in spanned) or len(set(spanned)) != len(spanned):
        raise r.err(f"{path}.coordinates", spanned, f"a list of distinct coordinate names from {sorted(coords)}")
    return Muscle(
        name=r.string(d, "name", path),
        max_isometric_force_N=r.number(d, "max_isometric_force_N", path, lo=0.0, strict_lo=True),
        optimal_fiber_length_m=r.number(d, "optimal_fiber_length_m", path, lo=0.0, hi=2.0, strict_lo=True),
        tendon_slack_length_m=r.number(d, "tendon_slack_length_m", path, lo=0.0, hi=2.0, strict_lo=True),
        pennation_angle_rad=r.number(d, "pennation_angle_rad", path, lo=0.0, hi=math.pi / 2 - 1e-3),
        max_contraction_velocity_lopt_per_s=r.number(d, "max_contraction_velocity_lopt_per_s", path, lo=0.0, strict_lo=True),
        coordinates=tuple(spanned),
        path=_read_path(r, r.get(d, "path", path), f"{path}.path", len(spanned)),
        lumped_from=tuple(d.get("lumped_from", ())),
    )


def _read_passive(r: Reader, d: Any, path: str, coords: set[str]) -> PassiveMoment:
    d = r.mapping(d, path)
    c = r.string(d, "coordinate", path)
    if c not in coords:
        raise r.err(f"{path}.coordinate", c, f"one of the joint coordinates {sorted(coords)}")
    keys = ("k1_N_m", "k2_per_rad", "k3_N_m", "k4_per_rad", "theta1_rad", "theta2_rad")
    vals = {k: r.number(d, k, path) for k in keys}
    vals["damping_N_m_s_per_rad"] = r.number(d, "damping_N_m_s_per_rad", path, lo=0.0)
    return PassiveMoment(coordinate=c, **vals)


def _check_tree(r: Reader, root: str, joints: list[Joint], bodies: list[Body], frames: tuple[str, ...] = ()) -> None:
    children = [j.child for j in joints]
    for f in frames:
        if f != root and f not in children:
            raise r.err("frames", f, f"every frame except the root '{root}' to be the child of a joint")
    for i, j in enumerate(joints):
        if children.count(j.child) > 1:
            raise r.err(f"joints[{i}].child", j.child, "each body to be the child of exactly one joint")
        if j.child == root:
            raise r.err(f"joints[{i}].child", j.child, f"not the root body '{root}'")
    for b in bodies:
        if b.name != root and b.name not in children:
            raise r.err("bodies", b.name, f"every body except the root '{root}' to be the child of a joint")
    # parents must come before children (topological order) so kinematics can run in one pass
    seen = {root}
    for i, j in enumerate(joints):
        if j.parent not in seen:
            raise r.err(f"joints[{i}].parent", j.parent,
                        "a body already reached from the root by earlier joints (list joints root-first)")
        seen.add(j.child)
    coords = [j.coordinate for j in joints]
    for i, c in enumerate(coords):
        if coords.count(c) > 1:
            raise r.err(f"joints[{i}].coordinate", c, "a coordinate name used by one joint only")


#: Top-level keys of a model file (models/FORMAT.md).
TOP_KEYS = {"format", "name", "source", "notes", "gravity_m_s2", "root", "platform_axis", "root_offset_m", "bodies",
            "joints", "hat", "passive_moments", "muscle_model", "contact", "muscles", "frames", "feet"}


def model_from_dict(data: Any, file: str | Path = "<memory>", sha256: str = "") -> Model:
    """Validate a parsed model document and build a ``Model``."""
    r = Reader(file, ModelFileError)
    d = r.mapping(data, "<top level>")
    fmt = d.get("format")
    if fmt != FORMAT_ID:
        raise r.err("format", fmt, f"'{FORMAT_ID}'")
    for key in d:
        if key not in TOP_KEYS:
            raise r.err(str(key), d[key], f"only the keys {sorted(TOP_KEYS)} (see models/FORMAT.md)")
    bodies, frames = _read_bodies(r, d), _read_frames(r, d)
    body_set = {b.name for b in bodies}
    for f in frames:
        if f in body_set:
            raise r.err("frames", f, "a frame name used once and by no body")
    root = r.string(d, "root", "")
    if root not in body_set | set(frames):
        raise r.err("root", root, f"the name of a body or frame ({sorted(body_set | set(frames))})")
    raw_joints = r.get(d, "joints", "")
    if not isinstance(raw_joints, list):
        raise r.err("joints", raw_joints, "a list of joints")
    joints = [_read_joint(r, j, f"joints[{i}]", body_set | set(frames)) for i, j in enumerate(raw_joints)]
    _check_tree(r, root, joints, bodies, frames)
    coords = {j.coordinate for j in joints}
    hat_body, sign = _read_hat(r, d, body_set)
    passive = r.mapping(r.get(d, "passive_moments", ""), "passive_moments")
    p_source = r.string(passive, "source", "passive_moments")
    raw_p = r.get(passive, "coordinates", "passive_moments")
    if not isinstance(raw_p, list):
        raise r.err("passive_moments.coordinates", raw_p, "a list")
    p_list = [_read_passive(r, p, f"passive_moments.coordinates[{i}]", coords) for i, p in enumerate(raw_p)]
    muscles = _read_muscles(r, d, coords)
    feet = _read_feet(r, d.get("feet"), body_set, coords)
    contact = None if feet else _read_contact(r, d, root)
    if feet and "contact" in d:
        raise r.err("contact", d["contact"], "no 'contact' in a model with 'feet' (each foot has its own sole)")
    muscle_model = _read_muscle_model(r, d)
    return Model(
        name=r.string(d, "name", ""), gravity_m_s2=r.vector(d, "gravity_m_s2", "", 3), root=root,
        platform_axis=r.vector(d, "platform_axis", "", 3), root_offset_m=r.vector(d, "root_offset_m", "", 3),
        bodies=tuple(bodies), joints=tuple(joints), hat_body=hat_body, hat_forward_sign=sign,
        passive_moments=tuple(p_list), passive_moments_source=p_source, muscles=tuple(muscles), contact=contact,
        muscle_model=muscle_model, source=dict(d.get("source", {})), notes=tuple(d.get("notes", ())),
        file=str(file), content_sha256=sha256, frames=frames, feet=feet)


def _read_bodies(r: Reader, d: dict) -> list[Body]:
    raw = r.get(d, "bodies", "")
    if not isinstance(raw, list) or not raw:
        raise r.err("bodies", raw, "a non-empty list of bodies")
    bodies = [_read_body(r, b, f"bodies[{i}]") for i, b in enumerate(raw)]
    names = [b.name for b in bodies]
    for i, n in enumerate(names):
        if names.count(n) > 1:
            raise r.err(f"bodies[{i}].name", n, "a body name used once")
    return bodies


def _read_frames(r: Reader, d: dict) -> tuple[str, ...]:
    """``frames``: the massless frames of multi-coordinate joints."""
    raw = d.get("frames", [])
    if not isinstance(raw, list) or any(not isinstance(f, str) or not f for f in raw):
        raise r.err("frames", raw, "a list of frame names (massless frames of multi-coordinate joints)")
    for f in raw:
        if raw.count(f) > 1:
            raise r.err("frames", f, "a frame name used once and by no body")
    return tuple(raw)


def _read_hat(r: Reader, d: dict, body_set: set[str]) -> tuple[str, float]:
    """(``hat.body``, ``hat.forward_sign``)."""
    hat = r.mapping(r.get(d, "hat", ""), "hat")
    body = r.string(hat, "body", "hat")
    if body not in body_set:
        raise r.err("hat.body", body, f"the name of a body ({sorted(body_set)})")
    sign = r.number(hat, "forward_sign", "hat")
    if sign not in (-1.0, 1.0):
        raise r.err("hat.forward_sign", sign, "+1 or -1")
    return body, sign


def _read_muscles(r: Reader, d: dict, coords: set[str]) -> list[Muscle]:
    raw = r.get(d, "muscles", "")
    if not isinstance(raw, list):
        raise r.err("muscles", raw, "a list of muscles")
    muscles = [_read_muscle(r, m, f"muscles[{i}]", coords) for i, m in enumerate(raw)]
    names = [m.name for m in muscles]
    for i, n in enumerate(names):
        if names.count(n) > 1:
            raise r.err(f"muscles[{i}].name", n, "a muscle name used once")
    return muscles


def _read_contact(r: Reader, d: dict, root: str) -> Contact:
    """``contact``: the sagittal model's sole on the root body."""
    c = r.mapping(r.get(d, "contact", ""), "contact")
    contact = Contact(body=r.string(c, "body", "contact"), heel_x_m=r.number(c, "heel_x_m", "contact"),
                      toe_x_m=r.number(c, "toe_x_m", "contact"), sole_y_m=r.number(c, "sole_y_m", "contact"))
    if contact.body != root:
        raise r.err("contact.body", contact.body, f"the root body '{root}' (feet in place on the platform)")
    if contact.heel_x_m >= contact.toe_x_m:
        raise r.err("contact.toe_x_m", contact.toe_x_m, f"a value > heel_x_m ({contact.heel_x_m})")
    return contact


def _read_muscle_model(r: Reader, d: dict) -> MuscleModelParameters:
    raw = r.mapping(d.get("muscle_model", {}), "muscle_model")
    defaults = MuscleModelParameters()
    keys = defaults.__dataclass_fields__
    unknown = set(raw) - set(keys)
    out = MuscleModelParameters(**{
        k: r.number(raw, k, "muscle_model", lo=0.0, default=getattr(defaults, k), strict_lo=k != "fiber_damping")
        for k in keys})
    if unknown:
        raise r.err(f"muscle_model.{sorted(unknown)[0]}", raw[sorted(unknown)[0]], f"only keys {sorted(keys)}")
    return out


def _read_feet(r: Reader, raw: Any, body_set: set[str], coords: set[str]) -> tuple[Foot, ...]:
    if raw is None:
        return ()
    if not isinstance(raw, list) or not raw:
        raise r.err("feet", raw, "a non-empty list of feet held on the platform")
    out = []
    for i, f in enumerate(raw):
        path = f"feet[{i}]"
        f = r.mapping(f, path)
        body = r.string(f, "body", path)
        if body not in body_set:
            raise r.err(f"{path}.body", body, f"the name of a body ({sorted(body_set)})")
        locked = f.get("locked_coordinates", [])
        if not isinstance(locked, list) or any(c not in coords for c in locked):
            raise r.err(f"{path}.locked_coordinates", locked, f"a list of coordinate names from {sorted(coords)}")
        foot = Foot(body, r.number(f, "heel_x_m", path), r.number(f, "toe_x_m", path),
                    r.number(f, "medial_z_m", path), r.number(f, "lateral_z_m", path), r.number(f, "sole_y_m", path),
                    tuple(locked))
        if foot.heel_x_m >= foot.toe_x_m:
            raise r.err(f"{path}.toe_x_m", foot.toe_x_m, f"a value > heel_x_m ({foot.heel_x_m})")
        if foot.medial_z_m == foot.lateral_z_m:
            raise r.err(f"{path}.lateral_z_m", foot.lateral_z_m, "a value different from medial_z_m")
        out.append(foot)
    return tuple(out)


def load_model(path: str | Path) -> Model:
    """Read and validate a model YAML file (its ``file`` is kept absolute: other processes, such as
    the OpenSim worker, run in other folders)."""
    path = Path(path).expanduser().resolve()
    if not path.is_file():
        raise ModelFileError(path, "<file>", "no such file", "an existing model YAML file (see models/)")
    try:
        text = path.read_text()
    except UnicodeDecodeError as exc:
        raise ModelFileError(path, "<file>", "binary data", "a model YAML text file (UTF-8)") from exc
    try:
        data = safe_load(text)
    except yaml.YAMLError as exc:
        raise ModelFileError(path, "<yaml>", str(exc).splitlines()[0], "valid YAML") from exc
    return model_from_dict(data, path, text_digest(text))
