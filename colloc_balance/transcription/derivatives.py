"""Exact first and second derivatives of the collocation NLP, assembled from per-point derivatives.

The NLP has a two-level structure: the decision vector w maps affinely to the arguments of one
point function at every collocation point, z_k = (A w + b)_k, and the objective and constraints
are a cheap "glue" expression of w and the stacked point outputs P = [P_1 ... P_n]:

    g(w) = G(w, P(w), p),   f(w) = F(w, P(w), p),   P_k = point(z_k, plat_k).

Differentiating the whole expanded graph at once (CasADi's default with ``expand``) costs ~20 s
at 50 intervals. Here the point function is differentiated once, symbolically and small, and the
chain rule is applied with sparse matrices:

    dP/dw = B A,             B = blockdiag_k(d point / d z at z_k)
    jac g = G_w + G_P B A
    grad f = F_w + (B A)^T F_P
    hess L = [I; BA]^T hess_(w,P) L_glue [I; BA] + A^T blockdiag_k(sum_i mu_ki hess P_ki) A

with L = sigma f + lambda^T g and mu = dL_glue/dP. The per-point Jacobians and Hessians are
evaluated through ``Function.map`` (one compiled SX graph looped over the points), so set-up is
about a second and each evaluation costs about as much as the fully expanded graph.
"""
from __future__ import annotations

from dataclasses import dataclass

import casadi as ca
import numpy as np

from colloc_balance.transcription.compiled import compiled


@dataclass
class NLPDerivatives:
    """CasADi Functions in the signatures ``nlpsol`` accepts as options grad_f, jac_g, hess_lag."""

    f: ca.MX  # the objective, as an expression of (w, p) that evaluates only what it needs
    g: ca.MX  # the constraints, likewise
    grad_f: ca.Function  # (x, p) -> (f, grad_f)
    jac_g: ca.Function  # (x, p) -> (g, jac_g)
    hess_lag: ca.Function  # (x, p, lam_f, lam_g) -> triu(hess of lam_f f + lam_g' g)

    def options(self) -> dict:
        return {"grad_f": self.grad_f, "jac_g": self.jac_g, "hess_lag": self.hess_lag}


def _blockdiag(blocks_side_by_side: ca.MX, n_cols_each: int) -> ca.MX:
    """Block-diagonal matrix from blocks stored side by side (the output layout of ``map``)."""
    return ca.diagcat(*ca.horzsplit(blocks_side_by_side, n_cols_each))


def _rows_used(pattern: ca.Sparsity, n_out: int, by_column: bool = False) -> set[int]:
    """Rows of the n_out x n_pts point-output matrix P that a pattern over vec(P) touches."""
    idx = pattern.get_col() if by_column else pattern.row()
    return {int(i) % n_out for i in idx}


def _glue_functions(glue: ca.Function) -> tuple:
    """The glue's derivatives, in SX (its graph is small): Functions of (w, P, p) for g and its Jacobians, f and its
    gradients, the values alone, and the Lagrangian's P-gradient and Hessian blocks (with lam_f, lam_g); and the
    patterns (F_P, H_wP, H_PP) that say which rows of P the objective and the curvature need."""
    gx = glue.expand()
    ws, Ps, ps = gx.sx_in(0), gx.sx_in(1), gx.sx_in(2)
    f_s, g_s = gx.call([ws, Ps, ps])
    lam_f, lam_g = ca.SX.sym("lam_f"), ca.SX.sym("lam_g", g_s.numel())
    vP = ca.vec(Ps)
    n_w = ws.numel()
    L_s = lam_f * f_s + ca.dot(lam_g, g_s)
    H_glue = ca.hessian(L_s, ca.vertcat(ws, vP))[0]
    H_ww, H_wP, H_PP = H_glue[:n_w, :n_w], H_glue[:n_w, n_w:], H_glue[n_w:, n_w:]
    F_P = ca.jacobian(f_s, vP).T  # sparse (ca.gradient would be dense)
    glue_g = ca.Function("glue_g", [ws, Ps, ps], [g_s, ca.jacobian(g_s, ws), ca.jacobian(g_s, vP)])
    glue_f = ca.Function("glue_f", [ws, Ps, ps], [f_s, ca.jacobian(f_s, ws).T, F_P])
    glue_values = ca.Function("glue_values", [ws, Ps, ps], [f_s, g_s])  # no derivatives: for f and g alone
    glue_h = ca.Function("glue_h", [ws, Ps, ps, lam_f, lam_g], [ca.jacobian(L_s, vP).T, H_ww, H_wP, H_PP])
    return glue_g, glue_f, glue_values, glue_h, (F_P, H_wP, H_PP)


def structured_derivatives(point: ca.Function, n_pts: int, plat: np.ndarray, w: ca.MX, p: ca.MX, Z: ca.MX,
                           glue: ca.Function, compile_points: bool = False) -> NLPDerivatives:
    """Derivatives of f(w) = F(w, P, p), g(w) = G(w, P, p) with P[:, k] = point(Z[:, k], plat[:, k]).

    ``point``: SX Function (z, plat) -> P_k (column vectors); ``Z``: MX n_in x n_pts, affine in the
    MX symbol ``w``; ``p``: the MX symbol of the NLP parameters; ``glue``: Function (w, P, p) -> (f, g)
    with P an n_out x n_pts matrix. Exact for any glue: rows of P outside those the objective and the
    glue's second derivatives touch only enter g and its Jacobian, which use the full P.
    ``compile_points``: the per-point Jacobians and Hessians inside grad_f, jac_g and hess_lag run as
    compiled code (``compiled``); f and g, which CasADi differentiates once more when it creates the
    solver, stay interpreted.
    """
    n_in, n_out = point.size1_in(0), point.size1_out(0)

    # Z is affine in w: vec(Z) = A w + b, evaluated as one sparse product (cheaper than Z's own graph)
    A = ca.DM(ca.Function("dZdw", [w], [ca.jacobian(ca.vec(Z), w)])(np.zeros(w.numel())))
    b = ca.DM(ca.Function("Z0", [w], [ca.vec(Z)])(np.zeros(w.numel())))
    Z = ca.reshape(ca.mtimes(A, w) + b, n_in, n_pts)

    glue_g, glue_f, glue_values, glue_h, (F_P, H_wP, H_PP) = _glue_functions(glue)
    n_g = glue_g.size1_out(0)

    # f, its gradient and the curvature of L depend only on a few rows of P (for the balance
    # problem: the cost signals); a point function restricted to them is ~10x cheaper
    rows = sorted(_rows_used(F_P.sparsity(), n_out) | _rows_used(H_PP.sparsity(), n_out)
                  | _rows_used(H_wP.sparsity(), n_out, by_column=True))
    z, pl = point.sx_in(0), point.sx_in(1)
    (pz,) = point.call([z, pl])
    pz_r = pz[rows]
    m = ca.SX.sym("m", n_out)
    point_val_jac = ca.Function("point_val_jac", [z, pl], [pz, ca.jacobian(pz, z)])
    point_rows = ca.Function("point_rows", [z, pl], [pz_r, ca.jacobian(pz_r, z)])
    point_hess = ca.Function("point_hess", [z, pl, m], [ca.hessian(ca.dot(m, pz), z)[0]])
    fast = compiled if compile_points else (lambda f: f)  # only where values are evaluated, never differentiated
    S = ca.DM(ca.Sparsity.triplet(n_out, len(rows), rows, list(range(len(rows)))), 1.0)  # P_k = S P_rows_k
    S_all = ca.DM(ca.Sparsity.triplet(n_out * n_pts, len(rows) * n_pts,
                                      [k * n_out + r for k in range(n_pts) for r in rows],
                                      list(range(len(rows) * n_pts))), 1.0)

    # assemble in MX
    lf, lg = ca.MX.sym("lam_f"), ca.MX.sym("lam_g", n_g)
    plat_dm = ca.DM(plat)

    P, J_blocks = fast(point_val_jac).map(n_pts)(Z, plat_dm)
    g, Gw, GP = glue_g(w, P, p)
    jac = Gw + ca.mtimes(ca.mtimes(GP, _blockdiag(J_blocks, n_in)), A)

    P_r, J_r_blocks = fast(point_rows).map(n_pts)(Z, plat_dm)
    P_partial = ca.mtimes(S, P_r)  # exact in every row f and the curvature of L depend on
    B_r = _blockdiag(J_r_blocks, n_in)  # d P_rows / dz
    f, Fw, FP = glue_f(w, P_partial, p)
    # dense: nlpsol copies the gradient into Ipopt's array as if dense (a sparse one leaves garbage)
    grad = ca.densify(Fw + ca.mtimes(A.T, ca.mtimes(B_r.T, ca.mtimes(S_all.T, FP))))

    mu, Hww, HwP, HPP = glue_h(w, P_partial, p, lf, lg)
    Hb = _blockdiag(fast(point_hess).map(n_pts)(Z, plat_dm, ca.reshape(mu, n_out, n_pts)), n_in)
    D_r = ca.mtimes(B_r, A)  # d P_rows / dw
    cross = ca.mtimes([HwP, S_all, D_r])
    H = Hww + cross + cross.T + ca.mtimes([D_r.T, ca.mtimes([S_all.T, HPP, S_all]), D_r]) \
        + ca.mtimes([A.T, Hb, A])
    # f on the interpreted graph: CasADi differentiates f once more when it creates the solver
    P_values = ca.mtimes(S, point_rows.map(n_pts)(Z, plat_dm)[0]) if compile_points else P_partial
    return NLPDerivatives(
        f=glue_values(w, P_values, p)[0], g=ca.densify(glue_values(w, point.map(n_pts)(Z, plat_dm), p)[1]),
        grad_f=ca.Function("nlp_grad_f", [w, p], [f, grad], ["x", "p"], ["f", "grad_f_x"]),
        jac_g=ca.Function("nlp_jac_g", [w, p], [ca.densify(g), jac], ["x", "p"], ["g", "jac_g_x"]),
        hess_lag=ca.Function("nlp_hess_l", [w, p, lf, lg], [ca.triu(H)],
                             ["x", "p", "lam_f", "lam_g"], ["triu_hess_gamma_x_x"]))
