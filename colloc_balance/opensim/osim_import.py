"""OpenSim gait2392 -> sagittal model file (formulation section 3).

Runs with the optional ``opensim`` package and must never import CasADi (the
two libraries cannot share a process). Everything is measured on the OpenSim
model itself: frame positions, inertias, the knee's coupled translation, the
rotation sense of each joint, musculotendon lengths and moment arms.

Reduction
---------
* Chain rooted at the foot (talus + calcaneus + toes, subtalar and mtp locked at 0),
  which moves with the platform: ankle (dorsiflexion +) -> tibia -> knee (flexion +)
  -> femur -> hip (flexion +) -> HAT (pelvis + torso, lumbar locked at 0).
* Left and right legs lumped: masses, inertias and muscle forces doubled; the left
  copy is the mirror image of the right one, so the lumped CoM lies in the midplane.
* Joint axes projected on the sagittal (z) axis. The ankle axis of gait2392 is oblique
  (z-component 0.979); the resulting kinematic error is measured by ``check-model``.
* The knee's tibia translation (a spline of knee angle in OpenSim) is re-expressed for the
  reversed joint (femur in tibia frame) and fitted by a degree-6 polynomial of knee flexion;
  the largest fit error (mm) is written into the model file.
"""
from __future__ import annotations

import hashlib
import math
from pathlib import Path
from typing import Any

import numpy as np

from colloc_balance.model import least_squares, path_fit
from colloc_balance.model.least_squares import matmul as mm  # the written numbers: the same bits on every CPU

# gait2392 names used by the reduction
BODIES = {
    "foot": ["talus_r", "calcn_r", "toes_r"],
    "tibia": ["tibia_r"],
    "femur": ["femur_r"],
    "hat": ["pelvis", "torso"],
}
FRAME_OF = {"foot": "talus_r", "tibia": "tibia_r", "femur": "femur_r", "hat": "pelvis"}
BILATERAL = {"foot", "tibia", "femur"}
# (sagittal joint, parent, child, our coordinate, OpenSim coordinate, sign: ours = sign * OpenSim,
#  OpenSim joint whose parent-frame origin is the joint centre)
JOINTS = [
    ("ankle", "foot", "tibia", "ankle_dorsiflexion", "ankle_angle_r", +1.0, "ankle_r"),
    ("knee", "tibia", "femur", "knee_flexion", "knee_angle_r", -1.0, "knee_r"),
    ("hip", "femur", "hat", "hip_flexion", "hip_flexion_r", +1.0, "hip_r"),
]
LOCKED = ["subtalar_angle_r", "mtp_angle_r", "hip_adduction_r", "hip_rotation_r",
          "subtalar_angle_l", "mtp_angle_l", "hip_adduction_l", "hip_rotation_l",
          "lumbar_extension", "lumbar_bending", "lumbar_rotation"]
TRUNK_MUSCLES = ["ercspn", "intobl", "extobl"]

#: Fit box of the path polynomials (deg), the balance range of motion: hip -30..90, knee 0..90, ankle -40..30.
FIT_RANGE_DEG = {"hip_flexion": (-30.0, 90.0), "knee_flexion": (0.0, 90.0), "ankle_dorsiflexion": (-40.0, 30.0)}
FIT_GRID = {"hip_flexion": 17, "knee_flexion": 13, "ankle_dorsiflexion": 11}
N_VALIDATION = 400
SPAN_TOL_M = 1e-4  # a coordinate is spanned when some moment arm exceeds 0.1 mm

#: Passive joint moments: coordinate-limit torques of Anderson (1999) / Anderson & Pandy (2001),
#: coefficients as tabulated by Falisse et al. (2019, J R Soc Interface 16:20190402) for one leg,
#: M = k1 exp(k2 (q - theta2)) + k3 exp(k4 (q - theta1)) - d qdot, q in OpenSim's convention.
PASSIVE_ONE_LEG = {
    "hip_flexion_r": dict(k=(-2.44, 5.05, 1.51, -21.88), theta=(-0.6981, 1.81)),
    "knee_angle_r": dict(k=(-6.09, 33.94, 11.03, -11.33), theta=(-2.4, 0.13)),
    "ankle_angle_r": dict(k=(-2.03, 38.11, 0.18, -12.12), theta=(-0.74, 0.52)),
}
PASSIVE_DAMPING_ONE_LEG = 0.1  # N m s/rad
PASSIVE_SOURCE = ("Coordinate-limit passive moments of Anderson (1999, PhD thesis) and Anderson & Pandy "
                  "(2001, J Biomech 34:153-161), one-leg coefficients as tabulated by Falisse et al. "
                  "(2019, J R Soc Interface 16:20190402), damping 0.1 N m s/rad per leg; doubled for the "
                  "lumped legs and converted to this model's coordinate signs.")
CREDITS = ("gait2392: Delp S.L., Loan J.P., Hoy M.G., Zajac F.E., Topp E.L., Rosen J.M., Thelen D.G., "
           "Anderson F.C., Seth A. License: Creative Commons CC BY 3.0. Cite Delp et al. 1990 "
           "(IEEE TBME 37:757-767), Yamaguchi & Zajac 1989, Anderson & Pandy 1999, 2001.")


class OsimImportError(RuntimeError):
    """The .osim file cannot be reduced (missing gait2392 component)."""


def _osim():
    import sys

    if "casadi" in sys.modules:
        raise OsimImportError("opensim cannot be imported in a process that has imported casadi (both bundle "
                           "libcasadi); run the importer in its own process (colloc-balance import-osim)")
    from colloc_balance.opensim import import_opensim

    try:
        return import_opensim()
    except ImportError as exc:  # pragma: no cover - depends on the environment
        raise OsimImportError("import-osim needs the optional 'opensim' package: "
                           "pip install 'colloc_balance[opensim]'") from exc


def _vec(v) -> np.ndarray:
    return np.array([v.get(0), v.get(1), v.get(2)])


def _round(x: float, digits: int = 10) -> float:
    """Round to significant digits so re-imports are byte-identical across machines."""
    if x == 0 or not math.isfinite(x):
        return 0.0 if x == 0 else x
    v = float(f"{x:.{digits}g}")
    return 0.0 if v == 0 else v


def _rl(xs, digits: int = 10) -> list[float]:
    return [_round(float(x), digits) for x in xs]


class _Osim:
    """Thin wrapper of a loaded OpenSim model at a controllable posture. ``bodies`` and ``coordinates``:
    the names the reduction needs (default: the sagittal reduction's); a missing one is an error."""

    def __init__(self, path: Path, bodies: list[str] | None = None, coordinates: list[str] | None = None):
        osim = _osim()
        self.osim = osim
        self.model = osim.Model(str(path))
        self.state = self.model.initSystem()
        self.coords = self.model.getCoordinateSet()
        self.bodies = self.model.getBodySet()
        if bodies is None:
            bodies = sum(BODIES.values(), []) + ["femur_l", "tibia_l", "talus_l", "calcn_l", "toes_l"]
        for name in bodies:
            if not self.bodies.contains(name):
                raise OsimImportError(f"{path}: body '{name}' not found; expected a gait2392 model")
        for c in coordinates if coordinates is not None else LOCKED + [j[4] for j in JOINTS]:
            if not self.coords.contains(c):
                raise OsimImportError(f"{path}: coordinate '{c}' not found; expected a gait2392 model")
        self.zero()

    def zero(self) -> None:
        for i in range(self.coords.getSize()):
            c = self.coords.get(i)
            c.setLocked(self.state, False)
            c.setValue(self.state, 0.0, False)
        self.model.realizePosition(self.state)

    def set(self, values: dict[str, float]) -> None:
        for k, v in values.items():
            self.coords.get(k).setValue(self.state, float(v), False)
        self.model.realizePosition(self.state)

    def origin(self, body: str) -> np.ndarray:
        return _vec(self.bodies.get(body).getPositionInGround(self.state))

    def rotation(self, body: str) -> np.ndarray:
        r = self.bodies.get(body).getTransformInGround(self.state).R()
        return np.array([[r.get(i, j) for j in range(3)] for i in range(3)])

    def station_in(self, body: str, point, other: str) -> np.ndarray:
        v = self.osim.Vec3(*[float(x) for x in point])
        return _vec(self.bodies.get(body).findStationLocationInAnotherFrame(self.state, v, self.bodies.get(other)))


def inertia_of(body) -> np.ndarray:
    """An OpenSim body's inertia matrix about its CoM, body axes (kg m^2)."""
    ib = body.getInertia()
    mom, prod = _vec(ib.getMoments()), _vec(ib.getProducts())
    return np.array([[mom[0], prod[0], prod[1]], [prod[0], mom[1], prod[2]], [prod[1], prod[2], mom[2]]])


def _lumped_body(o: _Osim, name: str) -> dict:
    """Mass, CoM and inertia (about the CoM, ground axes at the default pose) of a lumped body."""
    frame = o.origin(FRAME_OF[name])
    parts = []
    for bname in BODIES[name]:
        b = o.bodies.get(bname)
        m = b.getMass()
        rot = o.rotation(bname)
        com = o.origin(bname) + mm(rot, _vec(b.getMassCenter())) - frame
        i_com = rotated_inertia(rot, inertia_of(b))
        parts.append((m, com, i_com))
        if name in BILATERAL:
            mirror = np.diag([1.0, 1.0, -1.0])
            left = o.bodies.get(bname.replace("_r", "_l"))
            if abs(left.getMass() - m) > 1e-9:
                raise OsimImportError(f"body {bname}: left and right masses differ ({left.getMass()} vs {m}); "
                                   "lumping the legs needs a symmetric model")
            parts.append((m, mm(mirror, com), rotated_inertia(mirror, i_com)))
    mass, com, inertia = combined_mass(parts)
    if name in BILATERAL:
        com[2] = 0.0
    return {
        "name": name,
        "mass_kg": _round(mass),
        "com_m": _rl(com),
        "inertia_kg_m2": _rl([inertia[0, 0], inertia[1, 1], inertia[2, 2],
                              inertia[0, 1], inertia[0, 2], inertia[1, 2]]),
        "lumped_from": [b for b in BODIES[name]] + ([b.replace("_r", "_l") for b in BODIES[name]]
                                                    if name in BILATERAL else []),
    }


def _z_angle(rot: np.ndarray) -> float:
    return math.atan2(rot[1, 0], rot[0, 0])


def _joint_entry(o: _Osim, spec, posture: dict[str, float], report: list[str]) -> dict:
    """Joint frame data measured on OpenSim at the default pose, axis sense measured by a probe rotation."""
    jname, parent, child, coord, ocoord, sign, ojoint = spec
    o.zero()
    jc_ground = _vec(o.model.getJointSet().get(ojoint).getParentFrame().getPositionInGround(o.state))
    p_frame, c_frame = FRAME_OF[parent], FRAME_OF[child]
    parent_off = jc_ground - o.origin(p_frame)
    child_off = jc_ground - o.origin(c_frame)
    parent_off[2] = child_off[2] = 0.0
    # rotation sense: the child's rotation about z relative to the parent for our q = +0.1 rad
    probe = 0.1
    o.set({ocoord: sign * probe})
    rel = mm(o.rotation(p_frame).T, o.rotation(c_frame))
    measured = _z_angle(rel)
    axis_sign = 1.0 if measured > 0 else -1.0
    oc = o.coords.get(ocoord)
    lo, hi = sorted([sign * oc.getRangeMin(), sign * oc.getRangeMax()])
    entry: dict[str, Any] = {
        "name": jname, "type": "revolute", "parent": parent, "child": child, "coordinate": coord,
        "axis": [0.0, 0.0, axis_sign],
        "parent_offset_m": _rl(parent_off), "child_offset_m": _rl(child_off),
        "range_rad": _rl([lo, hi]), "default_rad": _round(posture[coord]),
        "opensim_coordinate": ocoord, "opensim_sign": sign,
    }
    report.append(f"  {jname}: rotation about z per rad of {coord}: {measured / probe:+.4f} "
                  f"(projection of the OpenSim axis on z)")
    o.zero()
    if jname == "knee":
        entry.update(_knee_translation(o, spec, child_off, report))
        entry["parent_offset_m"] = [0.0, 0.0, 0.0]
        entry["child_offset_m"] = [0.0, 0.0, 0.0]
    return entry


def _knee_translation(o: _Osim, spec, child_off, report) -> dict:
    """Femur origin in the tibia frame as polynomials of knee flexion (rad), fitted to OpenSim."""
    _, parent, child, _, ocoord, sign, _ = spec
    lo, hi = math.radians(-10.0), math.radians(120.0)
    f = np.linspace(lo, hi, 131)
    pts = []
    for fi in f:
        o.set({ocoord: sign * fi})
        pts.append(o.station_in(FRAME_OF[child], [0, 0, 0], FRAME_OF[parent]))
    o.zero()
    pts = np.array(pts)
    degree = 6
    polys, max_err = [], 0.0
    for ax in range(3):
        if ax == 2:
            polys.append([0.0])
            continue
        c = least_squares.polyfit(f, pts[:, ax], degree)
        c = _rl(c, 12)
        err = float(np.max(np.abs(np.polynomial.polynomial.polyval(f, c) - pts[:, ax])))
        max_err = max(max_err, err)
        polys.append(c)
    report.append(f"  knee: femur origin in tibia frame fitted by degree-{degree} polynomials of knee flexion "
                  f"over -10..120 deg, max error {max_err * 1e3:.4f} mm")
    return {"translation_m": {"x": polys[0], "y": polys[1], "z": polys[2]},
            "translation_fit_max_error_mm": _round(max_err * 1e3, 4)}


def _passive_entries() -> list[dict]:
    out = []
    for _, _, _, coord, ocoord, sign, _ in JOINTS:
        p = PASSIVE_ONE_LEG[ocoord]
        k1, k2, k3, k4 = p["k"]
        th1, th2 = p["theta"]
        # ours q = sign * q_os; generalized force ours M = sign * M_os(q_os = sign * q)
        # k exp(kk (q_os - th)) = k exp(sign*kk (q - sign*th)); the outer sign scales k
        terms = [(sign * k1 * 2, sign * k2, sign * th2), (sign * k3 * 2, sign * k4, sign * th1)]
        # keep the form k1 exp(k2 (q - theta2)) + k3 exp(k4 (q - theta1)), k2 > 0 for the first term
        terms.sort(key=lambda t: -t[1])
        (a1, a2, t2), (a3, a4, t1) = terms
        out.append({"coordinate": coord, "k1_N_m": _round(a1), "k2_per_rad": _round(a2), "k3_N_m": _round(a3),
                    "k4_per_rad": _round(a4), "theta1_rad": _round(t1), "theta2_rad": _round(t2),
                    "damping_N_m_s_per_rad": 2 * PASSIVE_DAMPING_ONE_LEG})
    return out


def _sample_postures(rng: np.random.Generator | None) -> np.ndarray:
    """Grid (rng None) or uniform random postures in the fit box, columns (ankle, knee, hip) rad."""
    names = ["ankle_dorsiflexion", "knee_flexion", "hip_flexion"]
    if rng is None:
        axes = [np.radians(np.linspace(*FIT_RANGE_DEG[n], FIT_GRID[n])) for n in names]
        mesh = np.meshgrid(*axes, indexing="ij")
        return np.stack([m.ravel() for m in mesh], axis=1)
    lo = np.radians([FIT_RANGE_DEG[n][0] for n in names])
    hi = np.radians([FIT_RANGE_DEG[n][1] for n in names])
    return lo + (hi - lo) * rng.random((N_VALIDATION, 3))


def sample_paths(o: _Osim, muscles: list[str], postures: np.ndarray,
                 spans: np.ndarray | None = None) -> tuple[np.ndarray, np.ndarray]:
    """OpenSim lengths (N, M) m and moment arms (N, M, 3) m in our coordinates (ankle, knee, hip).
    ``spans`` (M x 3, optional): the coordinates to ask about per muscle; the others' arms are left 0."""
    ms = o.model.getMuscles()
    objs = [ms.get(n) for n in muscles]
    cobjs = [o.coords.get(j[4]) for j in JOINTS]
    signs = [j[5] for j in JOINTS]
    lengths = np.zeros((len(postures), len(muscles)))
    arms = np.zeros((len(postures), len(muscles), 3))
    for i, q in enumerate(postures):
        o.set({j[4]: s * qi for j, s, qi in zip(JOINTS, signs, q)})
        for k, m in enumerate(objs):
            lengths[i, k] = m.getLength(o.state)
            for c in range(3):
                if spans is None or spans[k, c]:
                    # OpenSim's moment arm is -dl/dq_os; ours is -dl/dq = sign * (-dl/dq_os)
                    arms[i, k, c] = signs[c] * m.computeMomentArm(o.state, cobjs[c])
    o.zero()
    return lengths, arms


def _muscle_entries(o: _Osim, report: list[str]) -> list[dict]:
    ms = o.model.getMuscles()
    all_names = [ms.get(i).getName() for i in range(ms.getSize())]
    right = [n for n in all_names if n.endswith("_r")]
    leg = [n for n in right if n[:-2] not in TRUNK_MUSCLES] + [t + "_r" for t in TRUNK_MUSCLES if t + "_r" in right]
    q_fit = _sample_postures(None)
    q_val = _sample_postures(np.random.default_rng(2392))
    # the random validation postures first: the fit grid then asks OpenSim only about the coordinates they show
    # a muscle to span (a coordinate it does not cross has no moment arm; asking was half the import's time)
    l_val, r_val = sample_paths(o, leg, q_val)
    l_fit, r_fit = sample_paths(o, leg, q_fit, np.max(np.abs(r_val), axis=0) > SPAN_TOL_M)
    coord_names = [j[3] for j in JOINTS]
    out = []
    report.append(f"  {'muscle':<12} {'coords':<32} deg  len RMS/max mm   arm RMS/max mm")
    for k, name in enumerate(leg):
        m = ms.get(name)
        left = ms.get(name[:-2] + "_l")
        for getter in ("getMaxIsometricForce", "getOptimalFiberLength", "getTendonSlackLength",
                       "getPennationAngleAtOptimalFiberLength", "getMaxContractionVelocity"):
            if abs(getattr(m, getter)() - getattr(left, getter)()) > 1e-9:
                raise OsimImportError(f"muscle {name}: {getter} differs between sides; lumping needs symmetry")
        spanned = [c for c in range(3) if max(np.max(np.abs(r_fit[:, k, c])), np.max(np.abs(r_val[:, k, c])))
                   > SPAN_TOL_M]
        fit = path_fit.fit_path(q_fit[:, spanned], l_fit[:, k], r_fit[:, k][:, spanned],
                                q_val[:, spanned], l_val[:, k], r_val[:, k][:, spanned])
        coef = _rl(fit.coefficients, 12)
        # recompute the errors with the rounded coefficients that go into the file
        errs = path_fit.errors_mm(q_val[:, spanned], l_val[:, k], r_val[:, k][:, spanned], fit.exponents, coef)
        spanned_names = [coord_names[c] for c in spanned]
        report.append(f"  {name[:-2]:<12} {','.join(spanned_names) or '-':<32} {fit.degree:>3}  "
                      f"{errs[0]:6.3f}/{errs[1]:6.3f}   {errs[2]:6.3f}/{errs[3]:6.3f}{misses_target(errs)}")
        out.append({**muscle_entry(name[:-2], m, 2.0, spanned_names, fit, coef, errs),
                    "lumped_from": [name, name[:-2] + "_l"]})
    return out


def misses_target(errs) -> str:
    """The report's flag for a path fit whose length or moment-arm RMS (mm) misses its target."""
    ok = errs[0] < path_fit.LENGTH_RMS_TARGET_MM and errs[2] < path_fit.MOMENT_ARM_RMS_TARGET_MM
    return "" if ok else "  MISSES TARGET"


def muscle_entry(name: str, muscle, force_scale: float, coordinates: list[str], fit, coef, errs) -> dict:
    """A muscle of the model file: OpenSim's constants (the maximum force times ``force_scale``: 2 for a
    lumped left-right pair) and its path fit with the errors (mm) of the rounded coefficients ``coef``."""
    return {
        "name": name,
        "max_isometric_force_N": _round(force_scale * muscle.getMaxIsometricForce()),
        "optimal_fiber_length_m": _round(muscle.getOptimalFiberLength()),
        "tendon_slack_length_m": _round(muscle.getTendonSlackLength()),
        "pennation_angle_rad": _round(muscle.getPennationAngleAtOptimalFiberLength()),
        "max_contraction_velocity_lopt_per_s": _round(muscle.getMaxContractionVelocity()),
        "coordinates": coordinates,
        "path": {
            "exponents": [list(e) for e in fit.exponents],
            "coefficients_m": coef,
            "rms_length_error_mm": _round(errs[0], 4), "max_length_error_mm": _round(errs[1], 4),
            "rms_moment_arm_error_mm": _round(errs[2], 4), "max_moment_arm_error_mm": _round(errs[3], 4),
        },
    }


def _contact(o: _Osim, toe_length_m: float) -> dict:
    foot = o.origin("talus_r")
    heel = o.origin("calcn_r") - foot
    mtp = o.origin("toes_r") - foot
    return {"body": "foot", "heel_x_m": _round(heel[0]), "toe_x_m": _round(mtp[0] + toe_length_m),
            "sole_y_m": _round(min(heel[1], mtp[1]))}


def rotated_inertia(rot: np.ndarray, inertia: np.ndarray) -> np.ndarray:
    """R I R^T (kg m^2): an inertia tensor in the frame ``rot`` maps into (a mirror is its own transpose)."""
    return mm(mm(rot, inertia), rot.T)


def combined_mass(parts) -> tuple[float, np.ndarray, np.ndarray]:
    """(mass kg, centre of mass m, inertia about it kg m^2) of rigidly joined parts, each (mass kg, centre of mass m,
    inertia about its own centre of mass kg m^2) in one frame (parallel-axis theorem)."""
    mass = sum(p[0] for p in parts)
    com = sum(p[0] * p[1] for p in parts) / mass
    inertia = np.zeros((3, 3))
    for m, c, i_c in parts:
        d = c - com
        inertia += i_c + m * (mm(d, d) * np.eye(3) - np.outer(d, d))
    return mass, com, inertia


def existing_osim(path: str | Path) -> Path:
    """``path`` as a Path, or OsimImportError when no such file exists."""
    path = Path(path)
    if not path.is_file():
        raise OsimImportError(f"{path}: no such file; give a gait2392 .osim file")
    return path


def import_osim(path: str | Path, lean_deg: float = 5.0, toe_length_m: float = 0.05,
                name: str | None = None, log=print) -> dict:
    """Build the sagittal model document (a dict ready for YAML) from a gait2392 .osim file."""
    path = existing_osim(path)
    o = _Osim(path)
    report: list[str] = []
    lean = math.radians(lean_deg)
    posture = {"ankle_dorsiflexion": lean, "knee_flexion": 0.0, "hip_flexion": -lean}
    bodies = [_lumped_body(o, n) for n in ("foot", "tibia", "femur", "hat")]
    log("joints:")
    joints = [_joint_entry(o, spec, posture, report) for spec in JOINTS]
    for line in report:
        log(line)
    report.clear()
    log("musculotendon paths (errors on 400 random postures in the fit box, not the fit grid):")
    muscles = _muscle_entries(o, report)
    for line in report:
        log(line)
    contact = _contact(o, toe_length_m)
    sha = hashlib.sha256(path.read_bytes()).hexdigest()
    doc = {
        "format": "colloc_balance.model/1",
        "name": name or path.stem.split("_")[0] + "_sagittal",
        "source": {"file": path.name, "sha256": sha, "opensim_version": o.osim.__version__,
                   "credits": CREDITS,
                   "importer": "colloc-balance import-osim", "lean_deg": lean_deg, "toe_length_m": toe_length_m,
                   "fit_range_deg": {k: list(v) for k, v in FIT_RANGE_DEG.items()}},
        "notes": [
            "SI units throughout (m, kg, s, rad, N).",
            "Sagittal reduction of gait2392: foot (talus+calcn+toes, subtalar and mtp locked at 0) moves with "
            "the platform; legs lumped (masses, inertias, muscle forces doubled); lumbar locked; hip adduction "
            "and rotation locked at 0.",
            "Joint axes projected on z; the ankle axis of gait2392 is oblique (z-component 0.979).",
            "Default posture: ankle dorsiflexed and hip extended by lean_deg, so the legs lean forward and the "
            "HAT is upright (HAT angle 0).",
            "Heel = calcaneus origin; toe = mtp joint + toe_length_m (gait2392 has no contact geometry); "
            "sole = lower of the two.",
            "Trunk muscles (ercspn, intobl, extobl) span only the locked lumbar joint: constant length, no moment.",
        ],
        "gravity_m_s2": _rl(_vec(o.model.getGravity())),
        "root": "foot",
        "platform_axis": [1.0, 0.0, 0.0],
        "root_offset_m": [0.0, _round(-contact["sole_y_m"]), 0.0],
        "bodies": bodies,
        "joints": joints,
        "hat": {"body": "hat", "forward_sign": -1.0},
        "passive_moments": {"source": PASSIVE_SOURCE, "coordinates": _passive_entries()},
        "muscle_model": {"tendon_strain_at_one_norm_force": 0.049, "passive_fiber_strain_at_one_norm_force": 0.6,
                         "activation_time_constant_s": 0.015, "deactivation_time_constant_s": 0.060,
                         "activation_smoothing": 10.0, "fiber_damping": 0.0},
        "contact": contact,
        "muscles": muscles,
    }
    return doc


def dump_model_yaml(doc: dict) -> str:
    """YAML text with short numeric lists in flow style, stable key order."""
    import yaml

    class Dumper(yaml.SafeDumper):
        pass

    def represent_list(dumper, data):
        flow = all(isinstance(x, (int, float)) for x in data) or all(
            isinstance(x, list) and all(isinstance(y, int) for y in x) for x in data) and len(data) > 0
        if all(isinstance(x, list) for x in data) and data:
            return dumper.represent_sequence("tag:yaml.org,2002:seq", data, flow_style=True)
        return dumper.represent_sequence("tag:yaml.org,2002:seq", data, flow_style=bool(flow) and bool(data))

    def represent_float(dumper, value):
        return dumper.represent_scalar("tag:yaml.org,2002:float", repr(float(value)))

    Dumper.add_representer(list, represent_list)
    Dumper.add_representer(float, represent_float)
    header = ("# colloc_balance model file (format colloc_balance.model/1), SI units; see models/FORMAT.md.\n"
              "# Generated by `colloc-balance import-osim`; do not edit by hand, re-run the importer.\n")
    return header + yaml.dump(doc, Dumper=Dumper, sort_keys=False, width=100, allow_unicode=True)
