"""Re-scoring of a trajectory by the formulation cost on 1 ms samples (used to compare ours and Moco's)."""
from __future__ import annotations

from dataclasses import replace
from pathlib import Path

import numpy as np
import pytest

from colloc_balance.opensim import moco
from colloc_balance.transcription.ocp import build_ocp
from colloc_balance.problem.problem_file import load_problem
from colloc_balance.problem.sections import Excitation

ROOT = Path(__file__).resolve().parent.parent
#: the Moco comparison transcribes free excitations (one value per mesh node), not the spline
MOCO_CONTROL = {"excitation.parameterisation": "mesh"}


@pytest.fixture(scope="module")
def ocp():
    return build_ocp(load_problem(ROOT / "problems" / "set2_cond3.yaml", MOCO_CONTROL).with_intervals(6))


def test_constant_posture_scores_analytically(ocp):
    """Held at quiet standing the CoM stays over the same point of the platform (x = 0), the HAT
    angle and the activations are constant: the integral terms are value x 1000 samples/s x 1.5 s."""
    y0 = moco.initial_state(ocp)
    times = np.array([0.0, 0.5, 1.0, 1.5])
    terms, sig = moco.rescore(ocp, times, np.tile(y0[:, None], (1, 4)))
    p = dict(zip(("k_x", "k_theta", "k_mu", "k_xf", "k_vf", "k_af", "k_thetaf", "k_omegaf", "s_mu"),
                 ocp.parameters()))
    n_q, n_m = ocp.model.n_q, ocp.model.n_muscles
    sum_a2 = float(np.sum(y0[2 * n_q:2 * n_q + n_m] ** 2))
    theta0 = float(sig["theta_rad"][0])
    assert len(sig["t"]) == 1501
    assert terms["effort"] == pytest.approx(p["k_mu"] * p["s_mu"] * 1000 * 1.5 * sum_a2, rel=1e-12)
    assert terms["trunk"] == pytest.approx(p["k_theta"] * 1000 * 1.5 * theta0 ** 2, rel=1e-9, abs=1e-12)
    assert terms["terminal_trunk"] == pytest.approx(p["k_thetaf"] * 1000 * 0.015 * theta0 ** 2, rel=1e-9, abs=1e-12)
    assert abs(terms["com"]) < 1e-18 and abs(terms["terminal_com_vel"]) < 1e-18
    peaks = moco.trajectory_peaks(ocp, sig)
    assert all(abs(v) < 1e-9 for v in peaks.values())


def test_rescoring_our_optimum_agrees_with_its_objective():
    """On the collocation points the transcription's quadrature and the 1 ms re-sampling must agree
    to the interpolation error of a cubic through the points; 3 % on this 12-interval mesh."""
    from colloc_balance.solver.ipopt import Solver

    ocp = build_ocp(load_problem(ROOT / "problems" / "set1_trunk.yaml", MOCO_CONTROL).with_intervals(12))
    sol = Solver(ocp, print_level=0).solve()
    assert sol.success
    terms, _ = moco.rescore(ocp, sol.times, sol.states)
    assert sum(terms.values()) == pytest.approx(sol.objective, rel=0.03)


def test_moco_inputs_need_the_default_delay_and_mesh_excitations(ocp):
    spline = replace(ocp, problem=replace(ocp.problem, excitation=Excitation("spline", 15)))
    with pytest.raises(ValueError, match="parameterisation: mesh"):
        moco.worker_inputs(spline)
    inp = moco.worker_inputs(ocp)
    assert inp["t_window_s"][0] == pytest.approx(0.1)
    assert inp["mesh"][0] == pytest.approx(0.0) and inp["mesh"][-1] == pytest.approx(1.0)
    assert inp["terminal_samples"] == pytest.approx(15.0)
