"""The OpenSim/Moco model of benchmarks/vs_moco.py has our dynamics (checked in an OpenSim worker process).

At random states and excitations (posture within ±3 deg of quiet standing, speeds ±1 rad/s,
activations 0.3..0.8, tendon forces ±10 % of standing) the OpenSim model's state derivative,
platform reaction, CoM and HAT angle must equal ours. Tolerances:
- activation and tendon-force rates, CoM position and velocity, HAT angle: 1e-9 relative (same
  formulas, different code; round-off only);
- accelerations (and what depends on them: CoM acceleration, reaction, CoP): OpenSim gets the
  platform acceleration as 10 kHz samples interpolated linearly, which is off by at most
  a''_max dt^2 / 8 ~ 1e-5 m/s^2 between samples; 1e-3 rad/s^2, 1e-2 N and 1e-5 m leave room for
  the inertia ratios that turn that into joint accelerations.
"""
from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest

from colloc_balance.opensim import moco
from colloc_balance.transcription.ocp import build_ocp
from colloc_balance.opensim.bridge import opensim_available, run_task
from colloc_balance.problem.problem_file import load_problem
from colloc_balance.verify.simulate import explicit_dynamics

pytestmark = pytest.mark.skipif(not opensim_available(), reason="needs the optional 'opensim' package")
ROOT = Path(__file__).resolve().parent.parent
#: the Moco comparison transcribes free excitations (one value per mesh node), not the spline
MOCO_CONTROL = {"excitation.parameterisation": "mesh"}


@pytest.fixture(scope="module")
def compared():
    problem = load_problem(ROOT / "problems" / "set1_trunk.yaml", MOCO_CONTROL).with_intervals(10)
    ocp = build_ocp(problem)
    f, _ = explicit_dynamics(ocp)
    rng = np.random.default_rng(7)
    y0 = moco.initial_state(ocp)
    n_q, n_m = ocp.model.n_q, ocp.model.n_muscles
    points = []
    for _ in range(6):
        y = y0.copy()
        y[:n_q] += np.radians(rng.uniform(-3, 3, n_q))
        y[n_q:2 * n_q] = rng.uniform(-1, 1, n_q)
        y[2 * n_q:2 * n_q + n_m] = rng.uniform(0.3, 0.8, n_m)
        y[2 * n_q + n_m:] *= rng.uniform(0.9, 1.1, n_m)
        points.append({"t": float(rng.uniform(0.0, 0.4)), "y": y, "e": rng.uniform(0.01, 1.0, n_m)})
    inp = moco.worker_inputs(ocp)
    theirs = run_task("moco_dynamics", {k: inp[k] for k in ("doc", "com0_x_m", "accel_t", "accel_v")}
                      | {"points": points})
    return ocp, f, points, theirs


def test_state_derivatives_match(compared):
    ocp, f, points, theirs = compared
    n_q, n_m = ocp.model.n_q, ocp.model.n_muscles
    for k, p in enumerate(points):
        xp, vp, ap = ocp.problem.perturbation.evaluate(np.array([p["t"]]))
        ours = np.array(f(p["y"], p["e"], np.array([xp[0], vp[0], ap[0]]))).ravel()
        for key in ("ydot_toe", "ydot_heel"):
            osim = theirs[key][k]
            np.testing.assert_allclose(osim[:n_q], ours[:n_q], rtol=1e-12, atol=1e-12)
            np.testing.assert_allclose(osim[n_q:2 * n_q], ours[n_q:2 * n_q], rtol=0, atol=1e-3)
            np.testing.assert_allclose(osim[2 * n_q:], ours[2 * n_q:], rtol=1e-9, atol=1e-9)
        # the accelerations are not trivially zero: the check has teeth
        assert np.max(np.abs(ours[n_q:2 * n_q])) > 0.1


def test_com_hat_reaction_and_cop_match(compared):
    ocp, f, points, theirs = compared
    contact = ocp.model.contact
    for k, p in enumerate(points):
        t = np.array([p["t"]])
        sig = moco.trajectory_signals(ocp, t, p["y"][:, None], f)
        com = theirs["com"][k]
        np.testing.assert_allclose(100 * com[0], sig["x_cm"][0], rtol=1e-9, atol=1e-9)
        np.testing.assert_allclose(100 * com[1], sig["xdot_cm_s"][0], rtol=1e-9, atol=1e-9)
        np.testing.assert_allclose(100 * com[2], sig["xddot_cm_s2"][0], rtol=0, atol=1e-2)
        np.testing.assert_allclose(theirs["hat_sin"][k], np.sin(sig["theta_rad"][0]), rtol=1e-9, atol=1e-12)
        xp, vp, ap = ocp.problem.perturbation.evaluate(t)
        qdd = np.array(f(p["y"], p["e"], np.array([xp[0], vp[0], ap[0]]))).ravel()[ocp.model.n_q:2 * ocp.model.n_q]
        force = np.array(ocp.dyn.reaction(p["y"][:3], p["y"][3:6], qdd, xp[0], vp[0], ap[0])[0]).ravel()
        for side, x_side in (("toe", contact.toe_x_m), ("heel", contact.heel_x_m)):
            reac = theirs[f"reaction_{side}"][k]  # [moment about the weld point; force], ground axes
            np.testing.assert_allclose(reac[3:5], force[:2], rtol=0, atol=1e-2)
            # moment about the weld point on the sole = (CoP - point) * Fy
            assert x_side + reac[2] / reac[4] == pytest.approx(sig["cop_x_m"][0], abs=1e-5)


def test_moco_study_solves_a_few_iterations(compared):
    """The Moco study of benchmarks/vs_moco.py runs end to end (3 intervals, 3 iterations) and returns
    its trajectory from the state it was given at the window start."""
    ocp = compared[0]
    inp = moco.worker_inputs(ocp, max_iterations=3, threads=1)
    nodes = np.linspace(0.0, 1.0, 4)
    inp |= {"intervals": 3, "mesh": nodes.tolist()}
    out = run_task("moco_solve", inp, timeout_s=600)
    n_x = len(inp["y0"])
    assert out["states"].shape[0] == n_x and out["states"].shape[1] == len(out["times"])
    assert out["times"][0] == pytest.approx(0.1) and out["times"][-1] == pytest.approx(1.5)
    np.testing.assert_allclose(out["states"][:, 0], inp["y0"], rtol=0, atol=1e-9)
    assert int(out["iterations"]) == 3 and str(out["status"]) == "Maximum_Iterations_Exceeded"
    assert set(map(str, out["term_names"])) >= {"effort", "terminal_com", "terminal_trunk_vel"}
