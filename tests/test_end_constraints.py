"""The end criteria as constraints of the NLP (``end_constraints``): absent, the NLP and its configuration hash are
the study's; set, the collocated end lies within that fraction of the acceptance limits, and a refined mesh carries
their multipliers over."""
from __future__ import annotations

from pathlib import Path

import numpy as np

from colloc_balance.problem.problem_file import load_problem
from colloc_balance.solver.ipopt import Solver
from colloc_balance.solver.carry_over import carry_over
from colloc_balance.transcription.ocp import build_ocp
from colloc_balance.verify.checks import collocation_verdict

PROBLEMS = Path(__file__).resolve().parent.parent / "problems"
# no terminal cost: nothing but the constraints pulls the end toward standing
FREE_END = {"mesh.convergence.enabled": False, "mesh.intervals": 10, **{f"terminal_weights.{k}": 0.0 for k in
                                                                       ("k_xf", "k_vf", "k_af", "k_thetaf", "k_omegaf")}}


def _problem(**extra):
    return load_problem(PROBLEMS / "set1_trunk.yaml", {**FREE_END, **extra})


def test_absent_end_constraints_leave_the_nlp_and_hash_alone():
    plain, null = _problem(), _problem(end_constraints=None)
    assert plain.config_hash() == null.config_hash() and plain.end_constraint_fraction is None
    assert _problem(end_constraints=0.5).config_hash() != plain.config_hash()
    a, b = build_ocp(plain), build_ocp(_problem(end_constraints=0.5))
    assert a.n_end_rows == 0 and b.n_end_rows == 3
    assert len(b.lbg) == len(a.lbg) + 3
    np.testing.assert_array_equal(b.lbg[:-3], a.lbg)
    # the bounds are the fraction of the acceptance limits, in the units of the signals (cm, cm/s, rad)
    np.testing.assert_allclose(b.ubg[-3:], [0.25, 0.5, np.radians(0.5)])
    np.testing.assert_allclose(b.lbg[-3:], -b.ubg[-3:])


def test_end_constraints_hold_the_collocated_end():
    free = _problem()
    sol = Solver(build_ocp(free), print_level=0).solve(free)
    assert sol.success
    # without terminal terms the free end is rejected (measured: the CoM moves back at 5.8 cm/s at the end) ...
    assert not collocation_verdict(sol)["accepted"]
    held = _problem(end_constraints=0.5)
    sol = Solver(build_ocp(held), print_level=0).solve(held)
    assert sol.success
    v = collocation_verdict(sol)
    # ... with them it lies within half the limits (1e-6: Ipopt's constraint tolerance, in the rows' units)
    assert abs(v["com_cm"]) <= 0.25 + 1e-6 and abs(v["com_vel_cm_s"]) <= 0.5 + 1e-6
    assert abs(v["trunk_deg"]) <= 0.5 + 1e-4 and v["accepted"]

    finer = held.with_intervals(14)
    start = carry_over(sol, build_ocp(finer))
    assert len(start.lam_g) == len(build_ocp(finer).lbg)
    np.testing.assert_array_equal(start.lam_g[-3:], np.asarray(sol.lam_g)[-3:])  # one point: carried as it is
