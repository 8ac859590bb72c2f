"""The study's excitation model: the not-a-knot cubic spline through the knots, transcribed in a local
B-spline basis (formulation section 5)."""
from __future__ import annotations

from dataclasses import replace
from pathlib import Path

import casadi as ca
import numpy as np
import pytest
from scipy.interpolate import CubicSpline

from colloc_balance.output.summary import excitation_summary
from colloc_balance.problem.problem_file import load_problem
from colloc_balance.problem.sections import Excitation, Mesh
from colloc_balance.output.tables import write_knots_csv
from colloc_balance.solver.ipopt import solution_from_vectors
from colloc_balance.transcription import spline
from colloc_balance.transcription.ocp import build_ocp
from colloc_balance.verify.simulate import excitation_function, spline_knot_values

PROBLEMS = Path(__file__).resolve().parent.parent / "problems"
#: rounding of products of O(1) numbers summed over a few terms: 1e-12 leaves a margin of ~1e3 over it
EXACT = 1e-12


@pytest.mark.parametrize("n_knots", [4, 5, 7, 15])
def test_local_basis_is_the_not_a_knot_spline(n_knots):
    """Any coefficients give, at every time, scipy's not-a-knot CubicSpline through the values at the knots;
    at most 4 basis functions are non-zero anywhere; the first coefficient is the value at the first knot."""
    knots = np.linspace(0.1, 1.5, n_knots)
    c = np.random.default_rng(n_knots).uniform(-1, 2, size=(5, n_knots))
    t = np.linspace(0.1, 1.5, 1001)
    basis = spline.design_matrix(knots, t)
    reference = CubicSpline(knots, spline.knot_values(knots, c), axis=1)(t)
    np.testing.assert_allclose(c @ basis.T, reference, rtol=0, atol=EXACT)
    assert np.count_nonzero(basis, axis=1).max() <= 4
    np.testing.assert_allclose(basis[0], np.eye(n_knots)[0], atol=EXACT)
    np.testing.assert_allclose(spline.spline_function(knots, c)(t).T, reference, rtol=0, atol=EXACT)
    np.testing.assert_allclose(spline.coefficients_through(knots, spline.knot_values(knots, c)), c, atol=1e-10)


def test_breakpoints_drop_the_second_and_second_to_last_knot():
    knots = np.arange(15.0)
    assert list(spline.breakpoints(knots)) == [0.0] + list(np.arange(2.0, 13.0)) + [14.0]
    with pytest.raises(ValueError, match="at least 4 knots"):
        spline.breakpoints(np.arange(3.0))


@pytest.fixture(scope="module")
def spline_ocp():
    p = load_problem(PROBLEMS / "set2_cond4.yaml", {"mesh.convergence.enabled": False})
    p = replace(p, mesh=Mesh(12, "hermite-simpson"))
    assert p.excitation == Excitation("spline", 15)  # the shipped default
    return p, build_ocp(p)


def _spline_rows(ocp):
    """The slice of g holding the spline's rows (one per point after the delay and excitation), the last before
    the end rows (set2_cond4 has neither a static start nor end constraints)."""
    n = ocp.layout.n_m * int(np.sum(ocp.times > 0.1 + 1e-12))
    return slice(len(ocp.lbg) - ocp.n_end_rows - n, len(ocp.lbg) - ocp.n_end_rows)


def test_transcribed_excitations_are_the_spline_through_the_reported_knots(spline_ocp, tmp_path):
    """At random coefficients, the spline the rows tie every point's excitation to equals scipy's CubicSpline
    through the knot values that summary.json reports, to 1e-10; with the rows holding, so do the excitations the
    dynamics see at every collocation point after the delay; before it, the standing excitation; the replays'
    e(t) is the same function."""
    p, ocp = spline_ocp
    rng = np.random.default_rng(1)
    x, u, e, e_const = ocp.layout.split(ocp.w0)
    e = np.array(e)
    n_c = len(ocp.knot_times) - 1
    e[:, :n_c] = rng.uniform(0.01, 1.0, size=(e.shape[0], n_c))
    e[:, n_c:] = 0.0
    w = ocp.layout.pack(x, u, e, e_const)
    after = ocp.times > 0.1 + 1e-12
    g = np.array(ca.Function("g", [ocp.nlp["x"], ocp.nlp["p"]], [ocp.nlp["g"]])(w, ocp.parameters())).ravel()
    spline_at_points = -g[_spline_rows(ocp)].reshape(int(after.sum()), -1).T  # rows: point value - spline
    sol = solution_from_vectors(ocp, p, w, np.zeros(len(ocp.lbg)), np.zeros(len(w)))
    reported = excitation_summary(sol)
    assert reported["parameterisation"] == "spline"
    np.testing.assert_allclose(reported["knot_times_s"], np.linspace(0.1, 1.5, 15), atol=1e-15)
    values = np.array([reported["knot_values"][m.name] for m in ocp.model.muscles])
    np.testing.assert_array_equal(values, spline_knot_values(sol))
    write_knots_csv(tmp_path / "excitation_knots.csv", sol)  # the case folder's table: the same knots, 10 digits
    table = np.loadtxt(tmp_path / "excitation_knots.csv", delimiter=",", skiprows=1)
    header = (tmp_path / "excitation_knots.csv").read_text().splitlines()[0].split(",")
    assert header == ["time_s"] + [f"excitation_{m.name}" for m in ocp.model.muscles]
    np.testing.assert_allclose(table[:, 0], reported["knot_times_s"], rtol=1e-9)
    np.testing.assert_allclose(table[:, 1:].T, values, rtol=1e-9)
    reference = CubicSpline(reported["knot_times_s"], values, axis=1)(ocp.times[after])
    np.testing.assert_allclose(spline_at_points, reference, rtol=0, atol=1e-10)

    e[:, n_c:] = spline_at_points  # the rows hold: the points' excitations are the spline's
    held = solution_from_vectors(ocp, p, ocp.layout.pack(x, u, e, e_const), np.zeros(len(ocp.lbg)), np.zeros(len(w)))
    np.testing.assert_allclose(held.excitations[:, after], reference, rtol=0, atol=1e-10)
    standing = ocp.standing.excitation
    np.testing.assert_allclose(held.excitations[:, ~after], np.tile(standing[:, None], (1, np.sum(~after))),
                               atol=EXACT)
    np.testing.assert_allclose(values[:, 0], standing, atol=EXACT)  # continuous at the delay's end
    e_of_t = excitation_function(held)
    np.testing.assert_allclose(np.column_stack([e_of_t(t) for t in ocp.times[after]]), reference, atol=1e-10)


def test_each_point_excitation_is_tied_to_at_most_four_coefficients(spline_ocp):
    """The sparse basis: each spline row holds one point's excitation and at most 4 coefficients; the points'
    excitations are variables with the activation bounds as simple bounds; the coefficients have only a wide box."""
    p, ocp = spline_ocp
    w = ocp.nlp["x"]
    rows = ocp.nlp["g"][_spline_rows(ocp)]
    jac = ca.Function("j", [w, ocp.nlp["p"]], [ca.jacobian(rows, w)])(ocp.w0, ocp.parameters()).sparse().tocsr()
    assert np.diff(jac.indptr).max() <= 5
    lo, hi = p.bounds.activation
    _, _, e_lo, _ = ocp.layout.split(ocp.lbw)
    _, _, e_hi, _ = ocp.layout.split(ocp.ubw)
    n_c = len(ocp.knot_times) - 1
    assert np.all(np.asarray(e_lo)[:, n_c:] == lo) and np.all(np.asarray(e_hi)[:, n_c:] == hi)
    assert np.all(np.asarray(e_lo)[:, :n_c] == -10.0) and np.all(np.asarray(e_hi)[:, :n_c] == 10.0)
