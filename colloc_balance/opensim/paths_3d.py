"""The 3D importer's muscle paths: every muscle's musculotendon length and moment arms sampled from OpenSim on
random postures of the fit box (central differences of the lengths for the fit, ``computeMomentArm`` for the
validation, away from the conditional path points' switches), and each fitted by ``path_fit``."""
from __future__ import annotations

import math

import numpy as np

from colloc_balance.model import path_fit
from colloc_balance.opensim.osim_import import _Osim, _osim, _rl, misses_target, muscle_entry


SIDES = ("r", "l")
#: (our coordinate base, OpenSim coordinate base, sign: ours = sign * OpenSim)
LEG_COORDS = [("hip_flexion", "hip_flexion", 1.0), ("hip_adduction", "hip_adduction", 1.0),
              ("hip_rotation", "hip_rotation", 1.0), ("knee_flexion", "knee_angle", -1.0),
              ("ankle_dorsiflexion", "ankle_angle", 1.0), ("subtalar_angle", "subtalar_angle", 1.0),
              ("mtp_angle", "mtp_angle", 1.0)]
#: Balance fit box of every leg coordinate (deg); also the coordinate's range in the model file.
FIT_RANGE_DEG = {"hip_flexion": (-30.0, 90.0), "hip_adduction": (-20.0, 20.0), "hip_rotation": (-20.0, 20.0),
                 "knee_flexion": (-5.0, 90.0), "ankle_dorsiflexion": (-40.0, 30.0),
                 "subtalar_angle": (-20.0, 20.0), "mtp_angle": (-20.0, 20.0)}
N_FIT = 3000
#: Highest total degree tried by number of spanned coordinates (iliacus and psoas wrap over the pelvis
#: and need degree 7-8 in the three hip coordinates to meet the per-coordinate moment-arm target).
MAX_DEGREE = {0: 0, 1: 9, 2: 8, 3: 8, 4: 6}
N_VALIDATION = 600
FD_STEP_RAD = 1e-5
SPAN_TOL_M = 1e-4  # a coordinate is spanned when some moment arm exceeds 0.1 mm


#: OpenSim's moment arm jumps where a conditional path point switches on or off (iliacus and psoas at
#: 45 deg hip flexion, the hamstrings, gastrocnemii and vasti at their knee angles); no continuous path
#: model follows a jump, so the RMS targets are evaluated on postures farther than this from every
#: switch angle of the muscle (the error over all postures is reported beside it).
SWITCH_BAND_RAD = math.radians(3.0)


# ---------------------------------------------------------------- musculotendon paths
def _leg_coordinate_names() -> list[str]:
    return [f"{c}_{s}" for s in SIDES for c, _, _ in LEG_COORDS]


def _random_postures(rng: np.random.Generator, n: int) -> np.ndarray:
    """n x 14 postures (rad, our coordinates, both legs) uniform in the fit box."""
    lo = np.radians([FIT_RANGE_DEG[c][0] for _ in SIDES for c, _, _ in LEG_COORDS])
    hi = np.radians([FIT_RANGE_DEG[c][1] for _ in SIDES for c, _, _ in LEG_COORDS])
    return lo + (hi - lo) * rng.random((n, len(lo)))


def _set_leg_posture(o: _Osim, q: np.ndarray) -> None:
    vals = {}
    for i, (s, (_, osn, sign)) in enumerate((s, c) for s in SIDES for c in LEG_COORDS):
        vals[f"{osn}_{s}"] = sign * q[i]
    o.set(vals)


def sample_lengths_and_fd_arms(o: _Osim, muscles: list, postures: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Lengths (N, M) m and moment arms -dl/dq (N, M, 14) m by central differences of OpenSim's lengths.

    A leg's coordinate moves only that leg's muscles (their names end in the side), so only those are
    re-measured when it is perturbed; the other leg's arms about it are 0."""
    n, m, nc = len(postures), len(muscles), postures.shape[1]
    lengths, arms = np.zeros((n, m)), np.zeros((n, m, nc))
    coord_side = [s for s in SIDES for _ in LEG_COORDS]
    on_side = {s: [k for k, mu in enumerate(muscles) if mu.getName()[-1] == s] for s in SIDES}

    def lens(idx):
        return np.array([muscles[k].getLength(o.state) for k in idx])

    for i, q in enumerate(postures):
        _set_leg_posture(o, q)
        lengths[i] = lens(range(m))
        for c in range(nc):
            idx = on_side[coord_side[c]]
            qp, qm = q.copy(), q.copy()
            qp[c] += FD_STEP_RAD
            qm[c] -= FD_STEP_RAD
            _set_leg_posture(o, qp)
            lp = lens(idx)
            _set_leg_posture(o, qm)
            arms[i, idx, c] = -(lp - lens(idx)) / (2 * FD_STEP_RAD)
    o.zero()
    return lengths, arms


def sample_opensim_arms(o: _Osim, muscles: list, postures: np.ndarray,
                        spans: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Lengths and OpenSim's own computeMomentArm (N, M, 14), in our coordinate signs. ``spans`` (M x 14):
    the coordinates to ask about per muscle (the rest are left 0)."""
    cobjs = [(o.coords.get(f"{osn}_{s}"), sign) for s in SIDES for _, osn, sign in LEG_COORDS]
    n, m = len(postures), len(muscles)
    asked = [np.flatnonzero(spans[k]) for k in range(m)]
    lengths, arms = np.zeros((n, m)), np.zeros((n, m, len(cobjs)))
    for i, q in enumerate(postures):
        _set_leg_posture(o, q)
        for k, mu in enumerate(muscles):
            lengths[i, k] = mu.getLength(o.state)
            for c in asked[k]:
                co, sign = cobjs[c]
                arms[i, k, c] = sign * mu.computeMomentArm(o.state, co)
    o.zero()
    return lengths, arms


def conditional_switches(model, muscle_names: list[str], cmap: list) -> list[tuple[int, int, float]]:
    """(muscle index, coordinate index, switch angle in our sign (rad)) of every conditional path point:
    both ends of its active range. ``cmap``: [[ours, OpenSim, sign]] (works on any loaded OpenSim model)."""
    osim = _osim()
    where = {osn: (i, sign) for i, (_, osn, sign) in enumerate(cmap)}
    out = []
    for k, name in enumerate(muscle_names):
        pps = model.getMuscles().get(name).getGeometryPath().getPathPointSet()
        for i in range(pps.getSize()):
            c = osim.ConditionalPathPoint.safeDownCast(pps.get(i))
            if c is None or c.getCoordinate().getName() not in where:
                continue
            ci, sign = where[c.getCoordinate().getName()]
            out += [(k, ci, sign * c.get_range(0)), (k, ci, sign * c.get_range(1))]
    return out


def away_from_switches(postures: np.ndarray, switches: list, muscle: int, band: float = SWITCH_BAND_RAD) -> np.ndarray:
    """Mask of the postures (N x n, our coordinates) farther than ``band`` from every switch angle of ``muscle``."""
    keep = np.ones(len(postures), bool)
    for k, c, v in switches:
        if k == muscle:
            keep &= np.abs(postures[:, c] - v) > band
    return keep


def _muscle_entries(o: _Osim, report: list[str], log) -> tuple[list[dict], dict]:
    ms = o.model.getMuscles()
    names = [ms.get(i).getName() for i in range(ms.getSize())]
    objs = [ms.get(n) for n in names]
    coords = _leg_coordinate_names()
    rng = np.random.default_rng(2392)
    q_fit = _random_postures(rng, N_FIT)
    q_val = _random_postures(rng, N_VALIDATION)
    log(f"  sampling OpenSim: {N_FIT} fit postures (lengths, central-difference moment arms) ...")
    l_fit, r_fit = sample_lengths_and_fd_arms(o, objs, q_fit)
    log(f"  sampling OpenSim: {N_VALIDATION} validation postures (lengths, computeMomentArm) ...")
    # only the coordinates the fit postures show a muscle to span (OpenSim's moment arm of a coordinate a
    # muscle does not cross is 0, and asking for it was 80 % of the validation's cost)
    l_val, r_val = sample_opensim_arms(o, objs, q_val, np.max(np.abs(r_fit), axis=0) > SPAN_TOL_M)
    cmap = [[f"{c}_{s}", f"{osn}_{s}", sign] for s in SIDES for c, osn, sign in LEG_COORDS]
    switches = conditional_switches(o.model, names, cmap)
    out, worst = [], {"length_rms_mm": (0.0, ""), "arm_rms_mm": (0.0, ""), "length_max_mm": (0.0, ""),
                      "arm_max_mm": (0.0, "")}
    report.append(f"  {'muscle':<14} {'coordinates':<72} deg  len RMS/max mm   arm RMS (worst coordinate)/max mm")
    for k, name in enumerate(names):
        side = name[-1]
        spanned = [c for c in range(len(coords)) if coords[c].endswith("_" + side)
                   and max(np.max(np.abs(r_fit[:, k, c])), np.max(np.abs(r_val[:, k, c]))) > SPAN_TOL_M]
        keep = away_from_switches(q_val, switches, k)
        qv, lv, rv = q_val[keep][:, spanned], l_val[keep, k], r_val[keep, k][:, spanned]
        fit = path_fit.fit_path(q_fit[:, spanned], l_fit[:, k], r_fit[:, k][:, spanned], qv, lv, rv,
                                per_coordinate=True, max_degree=MAX_DEGREE)
        coef = _rl(fit.coefficients, 12)
        errs = list(path_fit.errors_mm(qv, lv, rv, fit.exponents, coef))
        # the moment-arm RMS written and checked is the worst coordinate's (the target is per coordinate)
        errs[2] = path_fit.worst_coordinate_rms_mm(qv, rv, fit.exponents, coef)
        all_rms = path_fit.worst_coordinate_rms_mm(q_val[:, spanned], r_val[:, k][:, spanned], fit.exponents, coef)
        for key, v in zip(("length_rms_mm", "length_max_mm", "arm_rms_mm", "arm_max_mm"), errs):
            if v > worst[key][0]:
                worst[key] = (v, name)
        sp_names = [coords[c] for c in spanned]
        near = f"  (all postures: arm RMS {all_rms:.3f}; {int((~keep).sum())} within 3 deg of a switch)" \
            if not keep.all() else ""
        report.append(f"  {name:<14} {','.join(sp_names) or '-':<72} {fit.degree:>3}  "
                      f"{errs[0]:6.3f}/{errs[1]:6.3f}   {errs[2]:6.3f}/{errs[3]:6.3f}{misses_target(errs)}{near}")
        out.append(muscle_entry(name, objs[k], 1.0, sp_names, fit, coef, errs))
    return out, worst
