"""OpenSim gait2392 -> 3D model file: both legs, 92 muscles, feet held on the platform.

Runs with the optional ``opensim`` package and must never import CasADi (see
``osim_import``). Everything is measured on the OpenSim model itself.

Reduction
---------
* Pelvis free (3 translations then the body-fixed tilt-list-rotation sequence, as OpenSim's
  CustomJoint): a chain of three sliders and three revolute joints through massless frames,
  parented to the platform frame. Torso merged into the pelvis (lumbar locked at 0).
* Hips 3 DoF (flexion, adduction, rotation, body-fixed), knees 1 DoF with the tibia's coupled
  translation fitted by degree-6 polynomials of knee flexion, ankles, subtalar and mtp joints on
  their oblique OpenSim axes. Coordinate signs: ours = OpenSim's except knee flexion (+ flexed).
* Both calcanei are welded to the platform at their default pose (``feet``); the mtp
  coordinates are locked there (the toes stay on the platform).
* All 92 muscles keep their own path (no lumping): the musculotendon length of each is a
  multivariate polynomial of the coordinates it spans, fitted to OpenSim's lengths and moment
  arms (central differences of OpenSim's lengths, step 1e-5 rad) on random postures of the fit
  box, and validated on other random postures against OpenSim's ``computeMomentArm``.
* The importer checks its own kinematic tree against OpenSim (body origins and orientations at
  random postures, numpy forward kinematics) and refuses to write a model that differs.
"""
from __future__ import annotations

import hashlib
import math
from pathlib import Path
from typing import Any

import numpy as np

from colloc_balance.model import least_squares
from colloc_balance.model.least_squares import matmul as mm  # the written numbers: the same bits on every CPU
from colloc_balance.opensim.osim_import import (CREDITS, OsimImportError, _Osim, _rl, _round, _vec,
                                                combined_mass, existing_osim, inertia_of, rotated_inertia)
from colloc_balance.opensim.paths_3d import FIT_RANGE_DEG, LEG_COORDS, N_FIT, N_VALIDATION, SIDES, _muscle_entries

BODY_NAMES = ["pelvis", "femur_r", "tibia_r", "talus_r", "calcn_r", "toes_r",
              "femur_l", "tibia_l", "talus_l", "calcn_l", "toes_l"]
PELVIS_ROT = ["pelvis_tilt", "pelvis_list", "pelvis_rotation"]
PELVIS_TRANS = ["pelvis_tx", "pelvis_ty", "pelvis_tz"]
#: Pelvis rotation ranges (deg): wide, no muscle path depends on them (a trunk-lean peak of ~50 deg must fit).
PELVIS_RANGE = {"pelvis_tilt": (-90.0, 90.0), "pelvis_list": (-60.0, 60.0), "pelvis_rotation": (-60.0, 60.0)}
PELVIS_TRANS_RANGE_M = 0.5  # +- around the default position
#: Largest body-origin difference to OpenSim the importer accepts (m): the knee's coupled translation
#: is a degree-6 fit of OpenSim's splines (its own max error is written into the file).
KINEMATICS_TOL_M = 5e-4
SOLE_HALF_WIDTH_M = 0.045
#: One-leg passive moments (Anderson 1999 / Anderson & Pandy 2001 as tabulated by Falisse et al. 2019),
#: OpenSim coordinate base -> (k1, k2, k3, k4), (theta1, theta2); M = k1 exp(k2 (q - th2)) + k3 exp(k4 (q - th1)).
PASSIVE = {
    "hip_flexion": ((-2.44, 5.05, 1.51, -21.88), (-0.6981, 1.81)),
    "hip_adduction": ((-0.03, 14.94, 0.03, -14.94), (-0.5, 0.5)),
    "hip_rotation": ((-0.03, 14.94, 0.03, -14.94), (-0.92, 0.92)),
    "knee_angle": ((-6.09, 33.94, 11.03, -11.33), (-2.4, 0.13)),
    "ankle_angle": ((-2.03, 38.11, 0.18, -12.12), (-0.74, 0.52)),
    "subtalar_angle": ((-60.21, 16.32, 60.21, -16.32), (-0.65, 0.65)),
    "mtp_angle": ((-0.9, 14.87, 0.18, -70.08), (0.0, 65.0 / 180.0 * math.pi)),
}
PASSIVE_DAMPING = 0.1  # N m s/rad per coordinate
PASSIVE_SOURCE = ("Coordinate-limit passive moments of Anderson (1999, PhD thesis) and Anderson & Pandy (2001, "
                  "J Biomech 34:153-161), one-leg coefficients as tabulated by Falisse et al. (2019, J R Soc "
                  "Interface 16:20190402), damping 0.1 N m s/rad, converted to this model's coordinate signs; "
                  "none on the pelvis coordinates.")


def _rot(axis, angle: float) -> np.ndarray:
    k = np.asarray(axis, float)
    kx = np.array([[0, -k[2], k[1]], [k[2], 0, -k[0]], [-k[1], k[0], 0]])
    return np.eye(3) + math.sin(angle) * kx + (1 - math.cos(angle)) * mm(kx, kx)


class _Osim3D(_Osim):
    """The OpenSim model with the 3D reduction's bodies and coordinates, and its joint frames and axes."""

    def __init__(self, path: Path):
        super().__init__(path, BODY_NAMES + ["torso"], self.opensim_coordinates())

    @staticmethod
    def opensim_coordinates() -> list[str]:
        return PELVIS_ROT + PELVIS_TRANS + [f"{o}_{s}" for s in SIDES for _, o, _ in LEG_COORDS] + \
            ["lumbar_extension", "lumbar_bending", "lumbar_rotation"]

    def joint_frames(self, joint: str) -> tuple[np.ndarray, np.ndarray]:
        """(joint centre in the parent body frame, in the child body frame) (m); orientations must be zero."""
        j = self.model.getJointSet().get(joint)
        out = []
        for frame in (j.getParentFrame(), j.getChildFrame()):
            off = self.osim.PhysicalOffsetFrame.safeDownCast(frame)
            if off is None:
                out.append(np.zeros(3))
                continue
            if np.max(np.abs(_vec(off.get_orientation()))) > 1e-12:
                raise OsimImportError(f"joint {joint}: a rotated joint frame is not supported by this importer")
            out.append(_vec(off.get_translation()))
        return out[0], out[1]

    def rotation_axis(self, joint: str, index: int = 0) -> np.ndarray:
        cj = self.osim.CustomJoint.safeDownCast(self.model.getJointSet().get(joint))
        ax = _vec(cj.getSpatialTransform().getTransformAxis(index).getAxis())
        return ax / math.sqrt(mm(ax, ax))


def _merged_pelvis(o: _Osim3D) -> dict:
    """Pelvis + torso (lumbar 0) in the pelvis frame: mass, CoM, inertia about the CoM."""
    parts = []
    r_p, p_p = o.rotation("pelvis"), o.origin("pelvis")
    for name in ("pelvis", "torso"):
        b = o.bodies.get(name)
        rot = mm(r_p.T, o.rotation(name))
        com = mm(r_p.T, o.origin(name) - p_p) + mm(rot, _vec(b.getMassCenter()))
        parts.append((b.getMass(), com, rotated_inertia(rot, inertia_of(b))))
    return _combine("pelvis", parts, ["pelvis", "torso"])


def _combine(name: str, parts, lumped: list[str]) -> dict:
    mass, com, inertia = combined_mass(parts)
    entry = {"name": name, "mass_kg": _round(mass), "com_m": _rl(com),
             "inertia_kg_m2": _rl([inertia[0, 0], inertia[1, 1], inertia[2, 2], inertia[0, 1], inertia[0, 2],
                                   inertia[1, 2]])}
    if len(lumped) > 1:
        entry["lumped_from"] = lumped
    return entry


def _body(o: _Osim3D, name: str) -> dict:
    b = o.bodies.get(name)
    return _combine(name, [(b.getMass(), _vec(b.getMassCenter()), inertia_of(b))], [name])


def _revolute(name, parent, child, coord, axis, p_off, c_off, rng_deg, default, ocoord, sign, translation=None):
    lo, hi = (math.radians(v) for v in rng_deg)
    entry: dict[str, Any] = {"name": name, "type": "revolute", "parent": parent, "child": child, "coordinate": coord,
                             "axis": _rl(axis), "parent_offset_m": _rl(p_off), "child_offset_m": _rl(c_off),
                             "range_rad": _rl([lo, hi]), "default_rad": _round(default)}
    if translation is not None:
        entry.update(translation)
    entry.update({"opensim_coordinate": ocoord, "opensim_sign": sign})
    return entry


def _knee_translation(o: _Osim3D, side: str, report: list[str]) -> dict:
    """Tibia origin in the femur frame as polynomials of knee flexion (rad), fitted to OpenSim."""
    f = np.linspace(math.radians(-10.0), math.radians(120.0), 131)
    pts = []
    for fi in f:
        o.set({f"knee_angle_{side}": -fi})
        pts.append(o.station_in(f"tibia_{side}", [0, 0, 0], f"femur_{side}"))
    o.zero()
    pts = np.array(pts)
    polys, max_err = [], 0.0
    for ax in range(3):
        c = least_squares.polyfit(f, pts[:, ax], 6)
        c = _rl(c, 12)
        max_err = max(max_err, float(np.max(np.abs(np.polynomial.polynomial.polyval(f, c) - pts[:, ax]))))
        polys.append(c)
    report.append(f"  knee_{side}: tibia origin in the femur frame, degree-6 polynomials of knee flexion over "
                  f"-10..120 deg, max error {max_err * 1e3:.4f} mm")
    return {"translation_m": {"x": polys[0], "y": polys[1], "z": polys[2]},
            "translation_fit_max_error_mm": _round(max_err * 1e3, 4)}


def _joints(o: _Osim3D, posture: dict[str, float], report: list[str]) -> tuple[list[dict], list[str]]:
    """Joint entries root first, and the massless frames they introduce."""
    joints, frames = [], []
    chain = ["platform"]
    for k, (c, ax) in enumerate(zip(PELVIS_TRANS, np.eye(3))):
        child = f"pelvis_frame_{k + 1}"
        frames.append(child)
        d = posture[c]
        joints.append({"name": f"ground_pelvis_{c[-2:]}", "type": "slider", "parent": chain[-1], "child": child,
                       "coordinate": c, "axis": _rl(ax), "parent_offset_m": [0.0, 0.0, 0.0],
                       "child_offset_m": [0.0, 0.0, 0.0],
                       "range_m": _rl([d - PELVIS_TRANS_RANGE_M, d + PELVIS_TRANS_RANGE_M]), "default_m": _round(d),
                       "opensim_coordinate": c, "opensim_sign": 1.0})
        chain.append(child)
    for k, c in enumerate(PELVIS_ROT):
        child = "pelvis" if k == 2 else f"pelvis_frame_{k + 4}"
        if child != "pelvis":
            frames.append(child)
        joints.append(_revolute(f"ground_pelvis_{c.split('_')[1]}", chain[-1], child, c, o.rotation_axis("ground_pelvis", k),
                                [0, 0, 0], [0, 0, 0], PELVIS_RANGE[c], posture[c], c, 1.0))
        chain.append(child)
    for side in SIDES:
        p_off, c_off = o.joint_frames(f"hip_{side}")
        parent = "pelvis"
        for k, (ours, osn, sign) in enumerate(LEG_COORDS[:3]):
            child = f"femur_{side}" if k == 2 else f"hip_{side}_frame_{k + 1}"
            if k < 2:
                frames.append(child)
            joints.append(_revolute(f"hip_{side}_{ours.split('_')[1]}", parent, child, f"{ours}_{side}",
                                    o.rotation_axis(f"hip_{side}", k), p_off if k == 0 else [0, 0, 0],
                                    c_off if k == 2 else [0, 0, 0], FIT_RANGE_DEG[ours], posture[f"{ours}_{side}"],
                                    f"{osn}_{side}", sign))
            parent = child
        knee_axis = -o.rotation_axis(f"knee_{side}", 0)  # flexion + = OpenSim knee angle -
        joints.append(_revolute(f"knee_{side}", f"femur_{side}", f"tibia_{side}", f"knee_flexion_{side}", knee_axis,
                                [0, 0, 0], [0, 0, 0], FIT_RANGE_DEG["knee_flexion"], posture[f"knee_flexion_{side}"],
                                f"knee_angle_{side}", -1.0, _knee_translation(o, side, report)))
        for jn, parent, child, (ours, osn, sign) in [
                ("ankle", f"tibia_{side}", f"talus_{side}", LEG_COORDS[4]),
                ("subtalar", f"talus_{side}", f"calcn_{side}", LEG_COORDS[5]),
                ("mtp", f"calcn_{side}", f"toes_{side}", LEG_COORDS[6])]:
            p_off, c_off = o.joint_frames(f"{jn}_{side}")
            joints.append(_revolute(f"{jn}_{side}", parent, child, f"{ours}_{side}", o.rotation_axis(f"{jn}_{side}"),
                                    p_off, c_off, FIT_RANGE_DEG[ours], posture[f"{ours}_{side}"], f"{osn}_{side}",
                                    sign))
    return joints, frames


# ---------------------------------------------------------------- numpy kinematics (self-check)
def _poly(c, q):
    return float(np.polynomial.polynomial.polyval(q, c))


def numpy_kinematics(joints: list[dict], q: dict[str, float]) -> dict[str, tuple[np.ndarray, np.ndarray]]:
    """(rotation, origin) in ground of every frame and body, platform at rest (same formulas as the
    CasADi tree, written again in numpy for the importer's own check)."""
    pose = {"platform": (np.eye(3), np.zeros(3))}
    for j in joints:
        rp, op = pose[j["parent"]]
        v = q[j["coordinate"]]
        if j["type"] == "slider":
            r_rel, p_rel = np.eye(3), np.asarray(j["parent_offset_m"]) + np.asarray(j["axis"]) * v \
                - np.asarray(j["child_offset_m"])
        else:
            r_rel = _rot(j["axis"], v)
            tr = np.zeros(3)
            if "translation_m" in j:
                tr = np.array([_poly(j["translation_m"][a], v) for a in "xyz"])
            p_rel = np.asarray(j["parent_offset_m"]) + tr - mm(r_rel, j["child_offset_m"])
        pose[j["child"]] = (mm(rp, r_rel), op + mm(rp, p_rel))
    return pose


def _opensim_values(joints: list[dict], q: dict[str, float]) -> dict[str, float]:
    return {j["opensim_coordinate"]: q[j["coordinate"]] * j["opensim_sign"] for j in joints}


def _check_kinematics(o: _Osim3D, joints: list[dict], report: list[str]) -> float:
    rng = np.random.default_rng(23)
    worst = worst_rot = 0.0
    for _ in range(20):
        q = {}
        for j in joints:
            lo, hi = j.get("range_rad", j.get("range_m"))
            q[j["coordinate"]] = lo + (hi - lo) * rng.random()
        o.zero()
        o.set(_opensim_values(joints, q))
        pose = numpy_kinematics(joints, q)
        for b in BODY_NAMES:
            r, p = pose[b]
            worst_rot = max(worst_rot, float(np.max(np.abs(r - o.rotation(b)))))
            worst = max(worst, float(np.max(np.abs(p - o.origin(b)))))
    o.zero()
    report.append(f"  tree vs OpenSim at 20 random postures: largest origin difference {worst * 1e3:.4f} mm "
                  f"(the knee translation fit), largest rotation-matrix entry difference {worst_rot:.1e}")
    if worst > KINEMATICS_TOL_M or worst_rot > 1e-9:
        raise OsimImportError(f"the imported tree differs from OpenSim by {worst * 1e3:.3f} mm / {worst_rot:.1e} "
                              "(rotation entry); the joint conventions of this file are not supported")
    return worst


def _passive_entries(joints: list[dict]) -> list[dict]:
    out = []
    for j in joints:
        base = j["opensim_coordinate"][:-2]
        if base not in PASSIVE:
            continue
        (k1, k2, k3, k4), (th1, th2) = PASSIVE[base]
        sign = j["opensim_sign"]
        terms = [(sign * k1, sign * k2, sign * th2), (sign * k3, sign * k4, sign * th1)]
        terms.sort(key=lambda t: -t[1])
        (a1, a2, t2), (a3, a4, t1) = terms
        out.append({"coordinate": j["coordinate"], "k1_N_m": _round(a1), "k2_per_rad": _round(a2),
                    "k3_N_m": _round(a3), "k4_per_rad": _round(a4), "theta1_rad": _round(t1),
                    "theta2_rad": _round(t2), "damping_N_m_s_per_rad": PASSIVE_DAMPING})
    return out


def _feet(o: _Osim3D, toe_length_m: float) -> list[dict]:
    out = []
    for side in SIDES:
        mtp = o.station_in(f"toes_{side}", [0, 0, 0], f"calcn_{side}")
        lateral = SOLE_HALF_WIDTH_M if side == "r" else -SOLE_HALF_WIDTH_M
        out.append({"body": f"calcn_{side}", "heel_x_m": 0.0, "toe_x_m": _round(mtp[0] + toe_length_m),
                    "medial_z_m": _round(-lateral), "lateral_z_m": _round(lateral),
                    "sole_y_m": _round(min(0.0, mtp[1])), "locked_coordinates": [f"mtp_angle_{side}"]})
    return out


def _default_posture(lean: float) -> dict[str, float]:
    q = {c: 0.0 for c in PELVIS_ROT + PELVIS_TRANS}
    for s in SIDES:
        q.update({f"hip_flexion_{s}": -lean, f"hip_adduction_{s}": 0.0, f"hip_rotation_{s}": 0.0,
                  f"knee_flexion_{s}": 0.0, f"ankle_dorsiflexion_{s}": lean, f"subtalar_angle_{s}": 0.0,
                  f"mtp_angle_{s}": 0.0})
    return q


def _place_on_platform(o: _Osim3D, joints: list[dict], posture: dict[str, float], feet: list[dict]) -> None:
    """Pelvis translations so that the soles' lower plane is at y = 0 and the heels' midpoint at x = z = 0."""
    pose = numpy_kinematics(joints, posture)
    heels = np.array([pose[f["body"]][1] + mm(pose[f["body"]][0], [0.0, f["sole_y_m"], 0.0]) for f in feet])
    mid = heels.mean(axis=0)
    posture["pelvis_tx"] -= mid[0]
    posture["pelvis_ty"] -= heels[:, 1].min()
    posture["pelvis_tz"] -= mid[2]
    for j in joints:
        if j["type"] == "slider":
            d = posture[j["coordinate"]]
            j["default_m"] = _round(d)
            j["range_m"] = _rl([d - PELVIS_TRANS_RANGE_M, d + PELVIS_TRANS_RANGE_M])


def import_osim_3d(path: str | Path, lean_deg: float = 5.0, toe_length_m: float = 0.05,
                   name: str | None = None, log=print) -> dict:
    """Build the 3D model document (a dict ready for YAML) from a gait2392 .osim file."""
    path = existing_osim(path)
    o = _Osim3D(path)
    report: list[str] = []
    posture = _default_posture(math.radians(lean_deg))
    bodies = [_merged_pelvis(o)] + [_body(o, b) for b in BODY_NAMES[1:]]
    joints, frames = _joints(o, posture, report)
    feet = _feet(o, toe_length_m)
    _place_on_platform(o, joints, posture, feet)
    _check_kinematics(o, joints, report)
    log("joints:")
    for line in report:
        log(line)
    report.clear()
    log("musculotendon paths (errors on random postures in the fit box, not the fit postures, farther than 3 deg "
        "from a conditional path point's switch angle):")
    muscles, worst = _muscle_entries(o, report, log)
    for line in report:
        log(line)
    log("worst: " + ", ".join(f"{k} {v:.3f} ({n})" for k, (v, n) in worst.items()))
    sha = hashlib.sha256(path.read_bytes()).hexdigest()
    return {
        "format": "colloc_balance.model/1",
        "name": name or path.stem.split("_")[0] + "_3d",
        "source": {"file": path.name, "sha256": sha, "opensim_version": o.osim.__version__, "credits": CREDITS,
                   "importer": "colloc-balance import-osim --reduction 3d", "lean_deg": lean_deg,
                   "toe_length_m": toe_length_m, "fit_range_deg": {k: list(v) for k, v in FIT_RANGE_DEG.items()},
                   "fit_postures": N_FIT, "validation_postures": N_VALIDATION},
        "notes": [
            "SI units throughout (m, kg, s, rad, N).",
            "3D gait2392: pelvis free (platform -> sliders tx, ty, tz -> tilt, list, rotation, body-fixed), "
            "torso merged into the pelvis (lumbar locked at 0), hips 3 DoF, knees with coupled tibia translation, "
            "ankles, subtalar and mtp on their OpenSim axes; every muscle on its own path.",
            "Coordinates as OpenSim's (same names, radians or metres) except knee_flexion = -knee_angle and "
            "ankle_dorsiflexion = ankle_angle; opensim_coordinate / opensim_sign give the map.",
            "Feet: the calcanei are welded to the platform at their default pose, mtp locked at 0 (toes on "
            "the platform). Sole rectangle: heel = calcaneus origin, toe = mtp joint + toe_length_m, half-width "
            f"{SOLE_HALF_WIDTH_M} m about the calcaneus x axis (gait2392 has no contact geometry).",
            "Default posture: ankles dorsiflexed and hips extended by lean_deg (pelvis upright); pelvis "
            "translations place the soles on y = 0 with the heels' midpoint at x = z = 0.",
            "Coordinate ranges are the fit box of the path polynomials (the polynomials are valid inside it).",
            "Trunk muscles (ercspn, intobl, extobl) span only the locked lumbar joint: constant length, no moment.",
        ],
        "gravity_m_s2": _rl(_vec(o.model.getGravity())),
        "root": "platform",
        "platform_axis": [1.0, 0.0, 0.0],
        "root_offset_m": [0.0, 0.0, 0.0],
        "frames": ["platform"] + frames,
        "bodies": bodies,
        "joints": joints,
        "hat": {"body": "pelvis", "forward_sign": -1.0},
        "passive_moments": {"source": PASSIVE_SOURCE, "coordinates": _passive_entries(joints)},
        "muscle_model": {"tendon_strain_at_one_norm_force": 0.049, "passive_fiber_strain_at_one_norm_force": 0.6,
                         "activation_time_constant_s": 0.015, "deactivation_time_constant_s": 0.060,
                         "activation_smoothing": 10.0, "fiber_damping": 0.0},
        "feet": feet,
        "muscles": muscles,
    }
