"""``colloc-balance check-model`` for 3D models (feet held on the platform) against OpenSim.

Rows: every muscle's path length and moment arms against OpenSim's ``computeMomentArm`` at
random in-range postures; inverse dynamics of the unconstrained tree (pelvis free, every force
of the OpenSim model disabled, lumbar locked) and the whole-body CoM at random states with the
platform moving; the feet constraints (zero at the default posture, Jacobian against central
differences); the 3D-vs-sagittal reduction error at symmetric postures. OpenSim runs in a
subprocess (``opensim.bridge``).
"""
from __future__ import annotations

from pathlib import Path

import casadi as ca
import numpy as np

from colloc_balance.dynamics import multibody
from colloc_balance.dynamics.system import build_dynamics
from colloc_balance.opensim.paths_3d import SWITCH_BAND_RAD, away_from_switches
from colloc_balance.model.model import Model
from colloc_balance.model.schema import load_model
from colloc_balance.opensim import bridge as opensim_bridge
from colloc_balance.opensim.check_rows import Row

#: Pelvis sampling around the default posture: rotations (rad), translations (m).
PELVIS_ROTATION_RAD = 0.5
PELVIS_TRANSLATION_M = 0.2
#: Symmetric postures of the reduction row (deg): ankle, knee, hip (the sagittal check's balance range).
SYMMETRIC_RANGE_DEG = {"ankle_dorsiflexion": (-15.0, 15.0), "knee_flexion": (0.0, 60.0), "hip_flexion": (-30.0, 90.0)}


def coordinate_map(model: Model) -> list[list]:
    """[[our coordinate, OpenSim coordinate, sign]] of every joint (ours = sign * OpenSim)."""
    out = []
    for j in model.joints:
        if not j.opensim_coordinate:
            raise ValueError(f"{model.file}: joint '{j.name}' has no opensim_coordinate; check-model needs the "
                             "OpenSim name of every coordinate (re-import the model)")
        out.append([j.coordinate, j.opensim_coordinate, j.opensim_sign])
    return out


def random_postures_3d(model: Model, n: int, rng) -> np.ndarray:
    """n x n_q postures: leg coordinates uniform in their ranges, the pelvis near its default."""
    q0 = np.array(model.default_posture_rad())
    out = np.tile(q0, (n, 1))
    for i, j in enumerate(model.joints):
        if j.coordinate.startswith("pelvis_t"):
            out[:, i] += rng.uniform(-PELVIS_TRANSLATION_M, PELVIS_TRANSLATION_M, n)
        elif j.coordinate.startswith("pelvis_"):
            out[:, i] += rng.uniform(-PELVIS_ROTATION_RAD, PELVIS_ROTATION_RAD, n)
        else:
            out[:, i] = rng.uniform(*j.range_rad, n)
    return out


def check_paths_3d(model: Model, dyn, osim: str, rng, n: int) -> list[Row]:
    postures = random_postures_3d(model, n, rng)
    ref = opensim_bridge.run_task("paths_3d", {"osim": osim, "muscles": [m.name for m in model.muscles],
                                               "coordinates": coordinate_map(model), "postures": postures})
    ours_l = np.zeros((n, model.n_muscles))
    ours_r = np.zeros((n, model.n_muscles, model.n_q))
    for i, q in enumerate(postures):
        l, _, r = dyn.paths(q, np.zeros(model.n_q))
        ours_l[i] = np.array(l).ravel()
        ours_r[i] = np.array(r).T
    dl = (ours_l - ref["lengths"]) * 1e3
    dr = (ours_r - ref["moment_arms"]) * 1e3
    # OpenSim's arms jump at a conditional path point's switch angle: the RMS rows leave out postures
    # within SWITCH_BAND of one (per muscle); the max rows and the all-postures RMS keep every posture
    switches = [(int(a), int(b), float(c)) for a, b, c in ref["switches"]]
    keep = np.stack([away_from_switches(postures, switches, k) for k in range(model.n_muscles)], axis=1)
    all_rms_r = np.sqrt(np.mean(dr ** 2, axis=0))
    # per muscle and spanned coordinate (the target is per muscle and coordinate)
    spanned = np.zeros((model.n_muscles, model.n_q), bool)
    for k, m in enumerate(model.muscles):
        for c in m.coordinates:
            spanned[k, model.coordinates.index(c)] = True
    rms_l = np.sqrt(np.sum(np.where(keep, dl ** 2, 0), axis=0) / keep.sum(axis=0))
    max_l = np.max(np.abs(dl), axis=0)
    rms_r = np.sqrt(np.sum(np.where(keep[:, :, None], dr ** 2, 0), axis=0) / keep.sum(axis=0)[:, None])  # M x n_q
    max_r = np.max(np.abs(dr), axis=0)
    unspanned = float(np.max(np.abs(np.where(spanned, 0.0, ref["moment_arms"] * 1e3))))
    names = [m.name for m in model.muscles]
    k_rms, c_rms = np.unravel_index(int(np.argmax(rms_r)), rms_r.shape)
    k_max, c_max = np.unravel_index(int(np.argmax(max_r)), max_r.shape)
    return [
        Row("path length RMS, worst muscle", float(rms_l.max()), 1.0, "mm", "accuracy target for every muscle",
            f"{names[int(rms_l.argmax())]}, {n} random postures, {model.n_muscles} muscles; RMS rows leave out "
            f"postures within {np.degrees(SWITCH_BAND_RAD):.0f} deg of a conditional path point's switch "
            f"({int((~keep).sum())} muscle-postures)"),
        Row("path length max, worst muscle", float(max_l.max()), 4.0, "mm",
            "smooth fit rides over kinks of wrap objects and conditional points", names[int(max_l.argmax())]),
        Row("moment arm RMS, worst muscle and coordinate", float(rms_r.max()), 2.0, "mm",
            "accuracy target for every muscle and coordinate", f"{names[k_rms]}, {model.coordinates[c_rms]}; "
            f"all postures: {float(all_rms_r.max()):.3f} mm "
            f"({names[np.unravel_index(int(np.argmax(all_rms_r)), all_rms_r.shape)[0]]})"),
        Row("moment arm max, worst muscle and coordinate", float(max_r.max()), 15.0, "mm",
            "OpenSim's arms jump where a path starts or stops wrapping", f"{names[k_max]}, {model.coordinates[c_max]}"),
        Row("moment arm about a coordinate not spanned, max", unspanned, 0.1, "mm",
            "the importer's span threshold (0.1 mm)", ""),
    ]


def random_states_3d(model: Model, n: int, rng) -> np.ndarray:
    q = random_postures_3d(model, n, rng)
    qd = rng.normal(0.0, 1.0, (n, model.n_q))
    qdd = rng.normal(0.0, 10.0, (n, model.n_q))
    plat = np.stack([rng.uniform(-0.2, 0.2, n), rng.uniform(-0.5, 0.5, n), rng.uniform(-5, 5, n)], axis=1)
    return np.hstack([q, qd, qdd, plat])


def check_dynamics_3d(model: Model, dyn, osim: str, rng, n: int) -> list[Row]:
    states = random_states_3d(model, n, rng)
    ref = opensim_bridge.run_task("full_id_3d", {"osim": osim, "coordinates": coordinate_map(model),
                                                 "platform_axis": list(model.platform_axis), "states": states})
    nq = model.n_q
    tau, fp, com = [], [], []
    for s in states:
        q, qd, qdd, (xp, vp, ap) = s[:nq], s[nq:2 * nq], s[2 * nq:3 * nq], s[3 * nq:]
        f, t = dyn.inverse_dynamics(q, qd, qdd, xp, vp, ap)
        tau.append(np.array(t).ravel())
        fp.append(float(f))
        com.append(np.array(dyn.com(q, qd, qdd, xp, vp, ap)[0]).ravel())
    err = np.abs(np.array(tau) - ref["tau"])
    scale = float(np.max(np.abs(ref["tau"])))
    worst = int(np.argmax(np.max(err, axis=0)))
    # the knee's coupled translation is a polynomial fit of OpenSim's splines (max error in the file)
    knee_mm = max(j.translation_fit_max_error_mm or 0.0 for j in model.joints)
    return [
        Row("inverse dynamics, generalised forces, max", float(err.max()), 1e-3 * scale, "N m|N",
            f"gait2392 itself (every force off): the knee translation is a fit ({knee_mm:.3f} mm), 1e-3 of the "
            "largest force", f"worst {model.coordinates[worst]}, largest |force| {scale:.0f}, {n} random states, "
            "platform moving"),
        Row("inverse dynamics, platform force, max", float(np.max(np.abs(np.array(fp) - ref["platform_force"]))),
            1e-3 * float(np.max(np.abs(ref["platform_force"]))), "N", "as above", ""),
        Row("whole-body CoM vs gait2392, max", float(np.max(np.abs(np.array(com) - ref["com"]))) * 1e3,
            0.1, "mm", "knee translation fit (tibia and below move with it)", ""),
    ]


def check_constraints(model: Model, dyn) -> list[Row]:
    """phi(q0) = 0 and J = dphi/dq against central differences at a random posture."""
    q0 = np.array(model.default_posture_rad())
    phi0 = float(np.max(np.abs(np.array(dyn.constraints(q0)[0]))))
    rng = np.random.default_rng(5)
    q = q0 + rng.normal(0, 0.05, len(q0))
    jac = np.array(dyn.constraints(q)[1])
    h = 1e-6
    fd = np.zeros_like(jac)
    for i in range(len(q)):
        e = np.zeros(len(q))
        e[i] = h
        fd[:, i] = (np.array(dyn.constraints(q + e)[0]).ravel() - np.array(dyn.constraints(q - e)[0]).ravel()) / (2 * h)
    return [
        Row("feet constraints at the default posture, max", phi0, 1e-12, "m|rad", "the targets are that pose", ""),
        Row("feet constraint Jacobian vs central differences", float(np.max(np.abs(jac - fd))), 1e-8, "-",
            "step 1e-6: truncation ~1e-12, round-off ~1e-10", f"{jac.shape[0]} rows"),
    ]


def check_reduction_3d(model: Model, dyn, sagittal_path: str | Path, rng, n: int) -> list[Row]:
    """CoM relative to the ankle, 3D model (talus frame, right leg) against the sagittal reduction, at
    symmetric postures (same ankle, knee and hip flexion both sides, everything else at its default)."""
    sag = load_model(sagittal_path)
    sdyn = build_dynamics(sag)
    names = ["ankle_dorsiflexion", "knee_flexion", "hip_flexion"]
    lo = np.radians([SYMMETRIC_RANGE_DEG[k][0] for k in names])
    hi = np.radians([SYMMETRIC_RANGE_DEG[k][1] for k in names])
    postures = lo + (hi - lo) * rng.random((n, 3))
    q0 = np.array(model.default_posture_rad())
    idx = {c: i for i, c in enumerate(model.coordinates)}
    s = multibody.tree_symbols(model)
    talus_pose = ca.Function("talus", [s.q, s.xp], [s.rotations["talus_r"], s.origins["talus_r"]])
    errs, zs = [], np.zeros(3)
    for p in postures:
        q = q0.copy()
        for side in ("r", "l"):
            for k, c in enumerate(names):
                q[idx[f"{c}_{side}"]] = p[k]
        r, o = talus_pose(q, 0.0)
        c3 = np.array(dyn.com(q, np.zeros(len(q)), np.zeros(len(q)), 0, 0, 0)[0]).ravel()
        rel3 = np.array(r).T @ (c3 - np.array(o).ravel())
        cs = np.array(sdyn.com(p, zs, zs, 0, 0, 0)[0]).ravel() - np.array(sag.root_offset_m)
        errs.append(np.linalg.norm(rel3[:2] - cs[:2]) * 1e3)
    bound = 0.8 * float(np.max(np.abs(np.degrees(postures[:, 0]))))
    return [
        Row("3D vs sagittal reduction: CoM rel. ankle, symmetric postures", float(np.max(errs)), max(bound, 1.0),
            "mm", "the sagittal axes are projections of the oblique ankle axis: 0.8 mm per deg of ankle angle",
            f"{n} postures, ankle -15..15, knee 0..60, hip -30..90 deg; mass 3D {model.total_mass_kg:.3f} vs "
            f"sagittal {sag.total_mass_kg:.3f} kg"),
        Row("3D vs sagittal reduction: total mass", abs(model.total_mass_kg - sag.total_mass_kg), 1e-6, "kg",
            "the same bodies", ""),
    ]


def run_3d(model: Model, osim: str, n_samples: int, seed: int, log, sagittal: str | Path | None) -> list[Row]:
    dyn = build_dynamics(model)
    rng = np.random.default_rng(seed)
    rows = check_paths_3d(model, dyn, osim, rng, 4 * n_samples) + check_dynamics_3d(model, dyn, osim, rng, n_samples)
    rows += check_constraints(model, dyn)
    sag = Path(sagittal) if sagittal else Path(model.file).with_name("gait2392_sagittal.yaml")
    if sag.is_file():
        rows += check_reduction_3d(model, dyn, sag, rng, n_samples)
    else:
        log(f"(no sagittal model at {sag}: the 3D-vs-sagittal rows are skipped; give --sagittal FILE)")
    return rows
