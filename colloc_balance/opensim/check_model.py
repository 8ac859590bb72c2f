"""``colloc-balance check-model``: a model file against OpenSim on the same inputs.

Each row compares one quantity, prints the measured error and the tolerance with its
reason, and the check passes only when every row is within tolerance. OpenSim runs
in a subprocess (``opensim.bridge``).
"""
from __future__ import annotations

from pathlib import Path

import numpy as np

from colloc_balance.opensim import bridge as opensim_bridge
from colloc_balance.dynamics import muscle as mus
from colloc_balance.dynamics.system import build_dynamics
from colloc_balance.model.model import Model
from colloc_balance.model.schema import load_model
from colloc_balance.opensim.check_rows import Row
from colloc_balance.opensim.osim_import import FIT_RANGE_DEG


def random_postures(n: int, rng: np.random.Generator) -> np.ndarray:
    """Uniform postures (ankle, knee, hip) in the path-fit box (rad)."""
    names = ["ankle_dorsiflexion", "knee_flexion", "hip_flexion"]
    lo = np.radians([FIT_RANGE_DEG[k][0] for k in names])
    hi = np.radians([FIT_RANGE_DEG[k][1] for k in names])
    return lo + (hi - lo) * rng.random((n, 3))


def _coordinate_order_check(model: Model) -> None:
    if model.coordinates != ("ankle_dorsiflexion", "knee_flexion", "hip_flexion"):
        raise ValueError(f"{model.file}: check-model compares the gait2392 sagittal reduction and expects "
                         f"coordinates (ankle_dorsiflexion, knee_flexion, hip_flexion); found {model.coordinates}")


def check_paths(model: Model, dyn, osim: str, rng, n: int) -> list[Row]:
    postures = random_postures(4 * n, rng)
    names = [m.lumped_from[0] if m.lumped_from else m.name for m in model.muscles]
    ref = opensim_bridge.run_task("paths", {"osim": osim, "muscles": names, "postures": postures})
    ours_l = np.zeros((len(postures), model.n_muscles))
    ours_r = np.zeros((len(postures), model.n_muscles, 3))
    for i, q in enumerate(postures):
        l, _, r = dyn.paths(q, np.zeros(3))
        ours_l[i] = np.array(l).ravel()
        ours_r[i] = np.array(r).T
    dl = (ours_l - ref["lengths"]) * 1e3
    dr = (ours_r - ref["moment_arms"]) * 1e3
    rms_l = np.sqrt(np.mean(dl ** 2, axis=0))
    rms_r = np.sqrt(np.mean(dr ** 2, axis=(0, 2)))
    max_l = np.max(np.abs(dl), axis=0)
    max_r = np.max(np.abs(dr), axis=(0, 2))
    mname = [m.name for m in model.muscles]
    n = len(postures)
    return [
        Row("path length RMS, worst muscle", float(rms_l.max()), 1.0, "mm",
            "accuracy target for every muscle", f"{mname[int(rms_l.argmax())]}, {len(postures)} random postures"),
        Row("path length max, worst muscle", float(max_l.max()), 3.0, "mm",
            "smooth fit rides over kinks of conditional points", mname[int(max_l.argmax())]),
        Row("moment arm RMS, worst muscle", float(rms_r.max()), 2.0, "mm",
            "accuracy target for every muscle", mname[int(rms_r.argmax())]),
        Row("moment arm max, worst muscle", float(max_r.max()), 8.0, "mm",
            "OpenSim's arms jump at conditional/moving points", mname[int(max_r.argmax())]),
    ]


def random_states(model: Model, n: int, rng) -> np.ndarray:
    """Rows [q (rad), qd (rad/s), qdd (rad/s^2), xp (m), vp (m/s), ap (m/s^2)] within the fit box."""
    q = random_postures(n, rng)
    qd = rng.normal(0.0, 2.0, (n, 3))
    qdd = rng.normal(0.0, 20.0, (n, 3))
    plat = np.stack([rng.uniform(-0.2, 0.2, n), rng.uniform(-0.5, 0.5, n), rng.uniform(-5, 5, n)], axis=1)
    return np.hstack([q, qd, qdd, plat])


def check_dynamics(model: Model, dyn, rng, n: int) -> list[Row]:
    states = random_states(model, n, rng)
    ref = opensim_bridge.run_task("reduced_id", {"model": model.file, "states": states})
    ours_tau, ours_f, ours_com = [], [], []
    for s in states:
        q, qd, qdd, (xp, vp, ap) = s[:3], s[3:6], s[6:9], s[9:12]
        f_p, tau = dyn.inverse_dynamics(q, qd, qdd, xp, vp, ap)
        ours_tau.append(np.array(tau).ravel())
        ours_f.append(float(f_p))
        ours_com.append(np.array(dyn.com(q, qd, qdd, xp, vp, ap)[0]).ravel())
    ref_tau = ref["tau"]
    e_tau = np.max(np.abs(np.array(ours_tau) - ref_tau[:, 1:]))
    scale = np.max(np.abs(ref_tau[:, 1:]))
    ref_f = ref_tau[:, 0] - float(ref["platform_mass"]) * states[:, 11]
    e_f = np.max(np.abs(np.array(ours_f) - ref_f))
    e_com = np.max(np.abs(np.array(ours_com) - ref["com"])) * 1e3
    return [
        Row("inverse dynamics joint moments, max", float(e_tau), 1e-6 * max(1.0, scale), "N m",
            "same model in OpenSim: round-off only (1e-6 of the largest moment)",
            f"largest |moment| {scale:.1f} N m, {len(states)} random states"),
        Row("inverse dynamics platform force, max", float(e_f), 1e-6 * max(1.0, np.max(np.abs(ref_f))), "N",
            "same model in OpenSim: round-off only", ""),
        Row("CoM position vs reduced OpenSim model, max", float(e_com), 1e-6, "mm", "round-off only", ""),
    ]


#: Balance range of motion used for the reduction-error row (deg): ankle, knee, hip.
BALANCE_RANGE_DEG = {"ankle_dorsiflexion": (-15.0, 15.0), "knee_flexion": (0.0, 60.0), "hip_flexion": (-30.0, 90.0)}


REDUCTION_MM_PER_ANKLE_DEG = 0.8


def check_reduction(model: Model, dyn, osim: str, rng, n: int) -> list[Row]:
    """Sagittal reduction error: CoM relative to the ankle against the full 3D gait2392.

    The gait2392 ankle axis is oblique (z-component 0.979): rotating it also moves the body out of
    the sagittal plane, which no planar model can follow. The error grows about 0.6 mm per degree
    of ankle angle (measured on a 5x5x5 grid: 9.6 mm at most over the balance range, 27.8 mm over
    the fit box, worst at the largest plantarflexion); each row's tolerance is the bound
    0.8 mm x the largest |ankle angle| (deg) of its postures.
    """
    z = np.zeros(3)

    def com_error(postures):
        ref = opensim_bridge.run_task("full_com", {"osim": osim, "postures": postures})
        ours = np.array([np.array(dyn.com(q, z, z, 0, 0, 0)[0]).ravel() - np.array(model.root_offset_m)
                         for q in postures])
        return np.linalg.norm(ours[:, :2] - ref["com"][:, :2], axis=1) * 1e3

    names = ["ankle_dorsiflexion", "knee_flexion", "hip_flexion"]
    lo = np.radians([BALANCE_RANGE_DEG[k][0] for k in names])
    hi = np.radians([BALANCE_RANGE_DEG[k][1] for k in names])
    balance = lo + (hi - lo) * rng.random((n, 3))
    box = random_postures(n, rng)
    q0 = np.array(model.default_posture_rad())[None, :]
    e0 = float(com_error(q0)[0])

    def bound(postures):
        return REDUCTION_MM_PER_ANKLE_DEG * max(0.5, float(np.max(np.abs(np.degrees(postures[:, 0])))))

    why = f"oblique ankle axis: bound {REDUCTION_MM_PER_ANKLE_DEG} mm per deg of ankle angle"
    return [
        Row("CoM rel. ankle vs full gait2392, initial posture", e0, bound(q0), "mm", why,
            f"ankle {np.degrees(q0[0, 0]):.1f} deg"),
        Row("CoM rel. ankle vs full gait2392, balance range", float(com_error(balance).max()), bound(balance),
            "mm", why, f"ankle -15..15, knee 0..60, hip -30..90 deg, {n} random postures"),
        Row("CoM rel. ankle vs full gait2392, whole fit box", float(com_error(box).max()), bound(box), "mm", why,
            f"ankle -40..30, knee 0..90, hip -30..90 deg, {n} random postures"),
    ]


def check_curves(model: Model) -> list[Row]:
    lm = np.linspace(0.3, 1.8, 61)
    v = np.linspace(-1.0, 1.0, 41)
    lt = np.linspace(0.99, 1.05, 31)
    fv = np.linspace(0.1, 1.7, 33)
    ft = np.linspace(0.0, 1.5, 31)
    ref = opensim_bridge.run_task("curves", {"lm_n": lm, "v_n": v, "lt_n": lt, "fv": fv, "ft_n": ft})
    mm = model.muscle_model
    kT = mus.tendon_stiffness_kT(mm.tendon_strain_at_one_norm_force)
    rows = []
    for name, ours, theirs in [
        ("active force-length", [float(mus.active_force_length(x)) for x in lm], ref["active_fl"]),
        ("passive force-length", [float(mus.passive_force_length(x, mm.passive_fiber_strain_at_one_norm_force))
                                  for x in lm], ref["passive_fl"]),
        ("force-velocity", [float(mus.force_velocity(x)) for x in v], ref["fv"]),
        ("force-velocity inverse", [float(mus.force_velocity_inverse(x)) for x in fv], ref["fv_inverse"]),
        ("tendon force-length", [float(mus.tendon_force_length(x, kT)) for x in lt], ref["tendon_fl"]),
        ("tendon inverse", [float(mus.tendon_length_from_force(x, kT)) for x in ft], ref["tendon_inverse"]),
    ]:
        rows.append(Row(f"DeGrooteFregly2016 {name}, max", float(np.max(np.abs(np.array(ours) - theirs))),
                        1e-9, "-", "same closed-form curve: round-off only", ""))
    same = (abs(float(ref["tendon_strain"]) - mm.tendon_strain_at_one_norm_force)
            + abs(float(ref["passive_strain"]) - mm.passive_fiber_strain_at_one_norm_force)
            + abs(float(ref["fiber_damping"]) - mm.fiber_damping) + abs(float(ref["width_scale"]) - 1.0))
    rows.append(Row("curve constants vs OpenSim defaults", same, 0.0, "-",
                    "tendon strain, passive strain, damping, width scale", ""))
    return rows


def format_rows(rows: list[Row]) -> str:
    lines = [f"{'check':<60} {'error':>11} {'tolerance':>11} {'unit':<5} ok   why / detail"]
    for r in rows:
        lines.append(f"{r.name:<60} {r.error:11.3e} {r.tolerance:11.3e} {r.unit:<5} "
                     f"{'yes' if r.ok else 'NO '}  {r.why}{'; ' + r.detail if r.detail else ''}")
    return "\n".join(lines)


def run(model_path: str | Path, osim: str | Path, n_samples: int = 50, seed: int = 1, log=print,
        sagittal: str | Path | None = None) -> bool:
    """Run every check, print the table; True when every row passes. ``sagittal``: the sagittal model
    a 3D model is compared with (default: gait2392_sagittal.yaml beside it)."""
    model = load_model(model_path)
    osim = str(Path(osim).resolve())
    if not Path(osim).is_file():
        raise FileNotFoundError(f"{osim}: no such .osim file (give the file the model was imported from)")
    if model.is_3d:
        from colloc_balance.opensim.check_model_3d import run_3d

        rows = run_3d(model, osim, n_samples, seed, log, sagittal) + check_curves(model)
    else:
        _coordinate_order_check(model)
        dyn = build_dynamics(model)
        rng = np.random.default_rng(seed)
        rows = (check_paths(model, dyn, osim, rng, n_samples) + check_dynamics(model, dyn, rng, n_samples)
                + check_reduction(model, dyn, osim, rng, n_samples) + check_curves(model))
    log(format_rows(rows))
    ok = all(r.ok for r in rows)
    log(f"check-model: {'PASS' if ok else 'FAIL'} ({sum(r.ok for r in rows)}/{len(rows)} rows within tolerance)")
    return ok
