"""The structure-exploiting NLP derivatives (``derivatives`` module) against two references:
CasADi's own AD on the fully expanded graph, and central finite differences."""
from __future__ import annotations

from dataclasses import replace
from pathlib import Path

import casadi as ca
import numpy as np
import pytest

from colloc_balance.transcription.ocp import build_ocp
from colloc_balance.problem.problem_file import load_problem
from colloc_balance.problem.sections import Delay, Excitation, Mesh

PROBLEMS = Path(__file__).resolve().parent.parent / "problems"
FIXED_MESH = {"mesh.convergence.enabled": False}  # one mesh: mesh convergence has its own tests (test_refinement.py)
#: both sides are exact AD of the same expressions: they differ only by rounding (~1e-16 seen)
AD_RTOL = 1e-11


def _variant(name: str):
    p = load_problem(PROBLEMS / "set1_trunk.yaml", FIXED_MESH)
    p = replace(p, mesh=Mesh(4, "hermite-simpson"))
    if name == "spline":
        p = replace(p, excitation=Excitation("spline", 5))
    elif name == "rigid":
        p = replace(p, tendon="rigid")
    elif name == "trapezoidal":
        p = replace(p, mesh=Mesh(6, "trapezoidal"))
    elif name == "free_constant":
        p = replace(p, delay=Delay(p.delay.duration_s, "free_constant"))
    return p


def _expanded_reference(ocp):
    nlp = ocp.nlp
    F = ca.Function("F", [nlp["x"], nlp["p"]], [nlp["f"], nlp["g"]]).expand()
    x, p = F.sx_in()
    f, g = F(x, p)
    lf, lg = ca.SX.sym("lf"), ca.SX.sym("lg", g.shape[0])
    return ca.Function("ref", [x, p, lf, lg], [ca.gradient(f, x), ca.jacobian(g, x),
                                               ca.triu(ca.hessian(lf * f + ca.dot(lg, g), x)[0])])


def _random_point(ocp, seed: int = 0):
    rng = np.random.default_rng(seed)
    w = ocp.w0 + 0.05 * rng.standard_normal(ocp.w0.shape)
    lam = rng.standard_normal(len(ocp.lbg))
    return w, lam


def _rel(a, b) -> float:
    a, b = ca.DM(a), ca.DM(b)
    return float(ca.norm_inf(a - b)) / float(ca.norm_inf(b))


@pytest.mark.parametrize("variant", ["default", "spline", "rigid", "trapezoidal", "free_constant"])
def test_structured_derivatives_equal_casadi_on_the_expanded_graph(variant):
    ocp = build_ocp(_variant(variant))
    d = ocp.derivatives
    w, lam = _random_point(ocp)
    par = ocp.parameters()
    grad, jac, hess = _expanded_reference(ocp)(w, par, 0.7, lam)
    f1, grad1 = d.grad_f(w, par)
    g1, jac1 = d.jac_g(w, par)
    hess1 = d.hess_lag(w, par, 0.7, lam)
    # same Jacobian sparsity; the Hessian's may hold a few more structural entries (products of
    # spline-basis columns that the expanded graph sees cancel), never fewer
    assert jac1.sparsity() == jac.sparsity()
    assert hess.sparsity().is_subset(hess1.sparsity())
    assert hess1.nnz() <= 1.05 * hess.nnz()
    assert _rel(grad1, grad) < AD_RTOL
    assert _rel(jac1, jac) < AD_RTOL
    assert _rel(hess1, hess) < AD_RTOL
    # nlpsol copies f, g and grad_f into Ipopt's arrays as dense vectors
    assert grad1.sparsity().is_dense() and g1.sparsity().is_dense()
    # the values passed along equal those of the NLP written the plain way (expanded mode)
    p = _variant(variant)
    plain = build_ocp(replace(p, solver=replace(p.solver, derivatives="expanded")))
    f_ref, g_ref = ca.Function("fg", [plain.nlp["x"], plain.nlp["p"]], [plain.nlp["f"], plain.nlp["g"]])(w, par)
    # the same arithmetic summed in another order: round-off only
    assert float(f1) == pytest.approx(float(f_ref), rel=1e-13)
    assert _rel(g1, g_ref) < 1e-13
    f_nlp, g_nlp = ca.Function("fg", [ocp.nlp["x"], ocp.nlp["p"]], [ocp.nlp["f"], ocp.nlp["g"]])(w, par)
    assert float(f_nlp) == pytest.approx(float(f_ref), rel=1e-13)
    assert _rel(g_nlp, g_ref) < 1e-13


def test_structured_jacobian_and_hessian_match_finite_differences():
    """Independent of any AD: central differences along random directions.
    Step 1e-6 on O(1) scaled variables: truncation ~h^2 * third derivatives, rounding ~eps/h;
    1e-5 relative covers both (observed ~1e-8)."""
    ocp = build_ocp(_variant("default"))
    d = ocp.derivatives
    w, lam = _random_point(ocp, seed=1)
    par = ocp.parameters()
    rng = np.random.default_rng(2)
    h = 1e-6
    _, jac = d.jac_g(w, par)
    hess_full = d.hess_lag(w, par, 1.0, lam)
    hess_full = np.array(hess_full + ca.triu(hess_full, False).T)  # triu -> full symmetric
    for _ in range(3):
        v = rng.standard_normal(w.shape)
        g_plus, _ = d.jac_g(w + h * v, par)
        g_minus, _ = d.jac_g(w - h * v, par)
        fd = (np.array(g_plus) - np.array(g_minus)).ravel() / (2 * h)
        ad = np.array(ca.mtimes(jac, v)).ravel()
        assert np.max(np.abs(fd - ad)) <= 1e-5 * np.max(np.abs(ad))

        def grad_lag(x):
            _, gf = d.grad_f(x, par)
            _, J = d.jac_g(x, par)
            return np.array(gf).ravel() + np.array(ca.mtimes(J.T, lam)).ravel()

        fd_h = (grad_lag(w + h * v) - grad_lag(w - h * v)) / (2 * h)
        ad_h = hess_full @ v
        assert np.max(np.abs(fd_h - ad_h)) <= 1e-5 * np.max(np.abs(ad_h))


def test_both_derivative_modes_take_the_same_ipopt_iterates():
    """Also catches any output Ipopt reads beyond what a Function writes (a sparse gradient once
    made the iterates differ from run to run)."""
    from colloc_balance.solver.ipopt import Solver

    p = _variant("default")
    p = replace(p, solver=replace(p.solver, max_iterations=5))
    objs = []
    for mode in ("structured", "expanded"):
        q = replace(p, solver=replace(p.solver, derivatives=mode))
        ocp = build_ocp(q)
        assert (ocp.derivatives is None) == (mode == "expanded")
        objs.append(Solver(ocp, print_level=0).solve().history["obj"])
    assert len(objs[0]) == len(objs[1]) == 6
    # the same iterates up to round-off: the two forms sum the derivatives in another order, and six Newton steps
    # carry those last bits along (1e-9 is far below any step's change)
    np.testing.assert_allclose(objs[0], objs[1], rtol=1e-9)
