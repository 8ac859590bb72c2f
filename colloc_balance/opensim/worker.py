"""OpenSim side of every comparison, run in its own process (OpenSim and CasADi cannot share one).

Usage: ``python -m colloc_balance.opensim.worker TASK INPUT.json OUTPUT.npz``

Tasks (inputs in the JSON, arrays out in the NPZ, SI units, our coordinate signs):
  paths         osim, muscles (OpenSim names), postures (N x 3: ankle, knee, hip) -> lengths, moment_arms
  full_com      osim, postures -> com (N x 3) of the full model in the talus_r frame
  reduced_id    model (YAML path), states (N x 12: q3 qd3 qdd3 xp vp ap) -> tau (N x 4), com (N x 3)
  paths_3d      osim, muscles, coordinates [[ours, OpenSim, sign]], postures (N x n ours) -> lengths (N x M),
                moment_arms (N x M x n) by computeMomentArm, only for the coordinates of each muscle's side,
                switches (K x 3: muscle, coordinate, angle in our sign) of the conditional path points
  full_id_3d    osim, coordinates [[ours, OpenSim, sign]], platform_axis, states (N x (3n + 3): q qd qdd xp vp ap,
                pelvis relative to the platform) -> tau (N x n, ours), platform_force (N), com (N x 3): the
                full gait2392 with every force disabled, lumbar locked at 0
  sto_kinematics osim, sto (a states.sto this package wrote) -> time (N), com, com_velocity (N x 3, ground) of the
                full model posed by every coordinate value and speed in the file (the others at 0)
  curves        grids -> OpenSim DeGrooteFregly2016Muscle curve values and default constants
  moco_dynamics doc (parsed model file), com0_x_m, accel_t/accel_v, points [{t, y, e}] -> state
                derivatives, weld reactions, CoM, HAT sin of the Moco model (colloc_balance.opensim.moco_model)
  moco_solve    the Moco study of benchmarks/vs_moco.py -> trajectory, objective, iterations, times
This module imports opensim, numpy and yaml only: never casadi.
"""
from __future__ import annotations

import json
import sys

import numpy as np

from colloc_balance.opensim import import_opensim as _osim  # imports opensim only when called

JOINT_COORDS = [("ankle_angle", 1.0), ("knee_angle", -1.0), ("hip_flexion", 1.0)]


def _opened(inp: dict) -> tuple:
    """The task's OpenSim model (``inp["osim"]``), initialised: (model, its default state)."""
    model = _osim().Model(inp["osim"])
    return model, model.initSystem()


def _set_posture(model, state, posture, sides=("r", "l")):
    cs = model.getCoordinateSet()
    for i in range(cs.getSize()):
        cs.get(i).setValue(state, 0.0, False)
    for (name, sign), val in zip(JOINT_COORDS, posture):
        for side in sides:
            cs.get(f"{name}_{side}").setValue(state, float(sign * val), False)
    model.realizePosition(state)


def task_paths(inp: dict) -> dict:
    model, state = _opened(inp)
    cs = model.getCoordinateSet()
    muscles = [model.getMuscles().get(n) for n in inp["muscles"]]
    coords = [(cs.get(f"{n}_r"), s) for n, s in JOINT_COORDS]
    postures = np.asarray(inp["postures"], float)
    lengths = np.zeros((len(postures), len(muscles)))
    arms = np.zeros((len(postures), len(muscles), 3))
    for i, p in enumerate(postures):
        _set_posture(model, state, p, sides=("r",))
        for k, m in enumerate(muscles):
            lengths[i, k] = m.getLength(state)
            for c, (co, sign) in enumerate(coords):
                arms[i, k, c] = sign * m.computeMomentArm(state, co)
    return {"lengths": lengths, "moment_arms": arms}


def task_full_com(inp: dict) -> dict:
    model, state = _opened(inp)
    talus = model.getBodySet().get("talus_r")
    out = []
    for p in np.asarray(inp["postures"], float):
        _set_posture(model, state, p)
        com = model.calcMassCenterPosition(state)
        loc = model.getGround().findStationLocationInAnotherFrame(state, com, talus)
        out.append([loc.get(0), loc.get(1), loc.get(2)])
    return {"com": np.array(out)}


def build_reduced_model(model_yaml: str):
    """An OpenSim model with the same bodies, joints and knee polynomials as the model file,
    on a 1 kg platform driven by a slider along x (independent implementation of the tree)."""
    from pathlib import Path

    from colloc_balance.opensim.moco_model import add_bodies, add_joint
    from colloc_balance.reader import safe_load

    osim = _osim()
    doc = safe_load(Path(model_yaml).read_text())
    m = osim.Model()
    m.setName(doc["name"] + "_reduced")
    m.setGravity(osim.Vec3(*doc["gravity_m_s2"]))
    platform = osim.Body("platform", 1.0, osim.Vec3(0), osim.Inertia(1, 1, 1))
    m.addBody(platform)
    slider = osim.SliderJoint("platform_slider", m.getGround(), platform)
    slider.updCoordinate().setName("platform_tx")
    m.addJoint(slider)
    bodies = add_bodies(m, doc)
    weld = osim.WeldJoint("root_weld", platform, osim.Vec3(*doc["root_offset_m"]), osim.Vec3(0),
                          bodies[doc["root"]], osim.Vec3(0), osim.Vec3(0))
    m.addJoint(weld)
    for j in doc["joints"]:
        add_joint(m, j, bodies)
    m.finalizeConnections()
    return m, [j["coordinate"] for j in doc["joints"]]


def task_reduced_id(inp: dict) -> dict:
    osim = _osim()
    model, coords = build_reduced_model(inp["model"])
    state = model.initSystem()
    cs = model.getCoordinateSet()
    names = ["platform_tx"] + coords
    solver = osim.InverseDynamicsSolver(model)
    taus, coms = [], []
    for row in np.asarray(inp["states"], float):
        n = len(coords)
        q, qd, qdd = row[:n], row[n:2 * n], row[2 * n:3 * n]
        xp, vp, ap = row[3 * n:3 * n + 3]
        vals = dict(zip(names, [xp, *q]))
        spds = dict(zip(names, [vp, *qd]))
        for nm in names:
            cs.get(nm).setValue(state, float(vals[nm]), False)
            cs.get(nm).setSpeedValue(state, float(spds[nm]))
        model.realizeVelocity(state)
        udot = osim.Vector(state.getNU(), 0.0)
        acc = dict(zip(names, [ap, *qdd]))
        # mobility order equals the coordinate-set order for this serial model; check it
        for i, nm in enumerate(names):
            if cs.get(i).getName() != nm:
                raise RuntimeError(f"unexpected coordinate order: {cs.get(i).getName()} vs {nm}")
            udot.set(i, float(acc[nm]))
        tau = solver.solve(state, udot)
        taus.append([tau.get(i) for i in range(tau.size())])
        com = model.calcMassCenterPosition(state)
        # whole-model CoM includes the 1 kg platform: remove it
        mp = 1.0
        mt = model.getTotalMass(state)
        pp = model.getBodySet().get("platform").getPositionInGround(state)
        coms.append([(com.get(i) * mt - mp * pp.get(i)) / (mt - mp) for i in range(3)])
    return {"tau": np.array(taus), "com": np.array(coms), "platform_mass": np.array(1.0)}


def _set_coordinates(model, state, cmap, q, qd=None) -> None:
    cs = model.getCoordinateSet()
    for i in range(cs.getSize()):
        cs.get(i).setValue(state, 0.0, False)
        cs.get(i).setSpeedValue(state, 0.0)
    for (_, osn, sign), v in zip(cmap, q):
        cs.get(osn).setValue(state, float(sign * v), False)
    if qd is not None:
        for (_, osn, sign), v in zip(cmap, qd):
            cs.get(osn).setSpeedValue(state, float(sign * v))
    model.realizeVelocity(state)


def task_paths_3d(inp: dict) -> dict:
    model, state = _opened(inp)
    cs = model.getCoordinateSet()
    cmap = inp["coordinates"]
    muscles = [model.getMuscles().get(n) for n in inp["muscles"]]
    postures = np.asarray(inp["postures"], float)
    lengths = np.zeros((len(postures), len(muscles)))
    arms = np.zeros((len(postures), len(muscles), len(cmap)))
    for i, q in enumerate(postures):
        _set_coordinates(model, state, cmap, q)
        for k, m in enumerate(muscles):
            lengths[i, k] = m.getLength(state)
            side = m.getName()[-2:]
            for c, (_, osn, sign) in enumerate(cmap):
                if osn.endswith(side) and not osn.startswith("pelvis"):
                    arms[i, k, c] = sign * m.computeMomentArm(state, cs.get(osn))
    from colloc_balance.opensim.paths_3d import conditional_switches

    switches = np.array(conditional_switches(model, inp["muscles"], cmap), float).reshape(-1, 3)
    return {"lengths": lengths, "moment_arms": arms, "switches": switches}


def _mobility_order(model) -> list[str]:
    """Coordinate names in the order of the state's generalised speeds (mobilized body, then its own order)."""
    cs = model.getCoordinateSet()
    keys = [(int(cs.get(i).getBodyIndex()), int(cs.get(i).getMobilizerQIndex()), cs.get(i).getName())
            for i in range(cs.getSize())]
    return [k[2] for k in sorted(keys)]


def task_full_id_3d(inp: dict) -> dict:
    osim = _osim()
    model = osim.Model(inp["osim"])
    forces = model.getForceSet()
    for i in range(forces.getSize()):
        forces.get(i).set_appliesForce(False)
    state = model.initSystem()
    cmap = inp["coordinates"]
    axis = np.asarray(inp["platform_axis"], float)
    n = len(cmap)
    order = _mobility_order(model)
    if state.getNU() != len(order):
        raise RuntimeError(f"{state.getNU()} speeds but {len(order)} coordinates")
    where = {name: i for i, name in enumerate(order)}
    solver = osim.InverseDynamicsSolver(model)
    ptrans = {"pelvis_tx": 0, "pelvis_ty": 1, "pelvis_tz": 2}
    taus, fps, coms = [], [], []
    for row in np.asarray(inp["states"], float):
        q, qd, qdd = row[:n].copy(), row[n:2 * n].copy(), row[2 * n:3 * n].copy()
        xp, vp, ap = row[3 * n:3 * n + 3]
        for c, (ours, _, _) in enumerate(cmap):  # pelvis translations in ground = platform + relative
            if ours in ptrans:
                q[c] += axis[ptrans[ours]] * xp
                qd[c] += axis[ptrans[ours]] * vp
                qdd[c] += axis[ptrans[ours]] * ap
        _set_coordinates(model, state, cmap, q, qd)
        udot = osim.Vector(state.getNU(), 0.0)
        for (_, osn, sign), v in zip(cmap, qdd):
            udot.set(where[osn], float(sign * v))
        tau = solver.solve(state, udot)
        t = np.array([tau.get(i) for i in range(tau.size())])
        taus.append([sign * t[where[osn]] for _, osn, sign in cmap])
        fps.append(sum(axis[k] * t[where[name]] for name, k in ptrans.items()))
        com = model.calcMassCenterPosition(state)
        coms.append([com.get(i) for i in range(3)])
    return {"tau": np.array(taus), "platform_force": np.array(fps), "com": np.array(coms)}


def task_sto_kinematics(inp: dict) -> dict:
    osim = _osim()
    model, state = _opened(inp)
    table = osim.TimeSeriesTable(inp["sto"])
    labels = list(table.getColumnLabels())
    cs = model.getCoordinateSet()
    columns = []  # (column, coordinate, "value" | "speed") of every /jointset/<joint>/<coordinate>/<kind> column
    for k, label in enumerate(labels):
        parts = label.split("/")
        if len(parts) == 5 and parts[1] == "jointset" and parts[4] in ("value", "speed"):
            columns.append((k, cs.get(parts[3]), parts[4]))
    coms, vels = [], []
    for i in range(table.getNumRows()):
        row = table.getRowAtIndex(i)
        for c in range(cs.getSize()):
            cs.get(c).setValue(state, 0.0, False)
            cs.get(c).setSpeedValue(state, 0.0)
        for k, coordinate, kind in columns:
            if kind == "value":
                coordinate.setValue(state, float(row[k]), False)
            else:
                coordinate.setSpeedValue(state, float(row[k]))
        model.realizeVelocity(state)
        p, v = model.calcMassCenterPosition(state), model.calcMassCenterVelocity(state)
        coms.append([p.get(j) for j in range(3)]), vels.append([v.get(j) for j in range(3)])
    return {"time": np.array(table.getIndependentColumn()), "com": np.array(coms), "com_velocity": np.array(vels)}


def task_curves(inp: dict) -> dict:
    osim = _osim()
    mus = osim.DeGrooteFregly2016Muscle()
    mus.finalizeFromProperties()
    lm = np.asarray(inp["lm_n"], float)
    v = np.asarray(inp["v_n"], float)
    lt = np.asarray(inp["lt_n"], float)
    fv = np.asarray(inp["fv"], float)
    ft = np.asarray(inp["ft_n"], float)
    return {
        "active_fl": np.array([mus.calcActiveForceLengthMultiplier(x) for x in lm]),
        "passive_fl": np.array([mus.calcPassiveForceMultiplier(x) for x in lm]),
        "fv": np.array([mus.calcForceVelocityMultiplier(x) for x in v]),
        "fv_inverse": np.array([mus.calcForceVelocityInverseCurve(x) for x in fv]),
        "tendon_fl": np.array([mus.calcTendonForceMultiplier(x) for x in lt]),
        "tendon_inverse": np.array([mus.calcTendonForceLengthInverseCurve(x) for x in ft]),
        "tendon_strain": np.array(mus.get_tendon_strain_at_one_norm_force()),
        "passive_strain": np.array(mus.get_passive_fiber_strain_at_one_norm_force()),
        "fiber_damping": np.array(mus.get_fiber_damping()),
        "width_scale": np.array(mus.get_active_force_width_scale()),
    }


def task_moco_dynamics(inp: dict) -> dict:
    from colloc_balance.opensim.moco_model import dynamics_at

    return dynamics_at(inp["doc"], inp["com0_x_m"], inp["accel_t"], inp["accel_v"], inp["points"])


def task_moco_solve(inp: dict) -> dict:
    from colloc_balance.opensim.moco_model import solve_study

    return solve_study(inp)


TASKS = {"paths": task_paths, "paths_3d": task_paths_3d, "full_id_3d": task_full_id_3d, "full_com": task_full_com, "reduced_id": task_reduced_id,
         "sto_kinematics": task_sto_kinematics, "curves": task_curves,
         "moco_dynamics": task_moco_dynamics, "moco_solve": task_moco_solve}


def main(argv: list[str]) -> int:
    if len(argv) != 3 or argv[0] not in TASKS:
        print(__doc__, file=sys.stderr)
        return 2
    inp = json.load(open(argv[1]))
    out = TASKS[argv[0]](inp)
    np.savez(argv[2], **out)
    return 0


if __name__ == "__main__":
    sys.exit(main(sys.argv[1:]))
