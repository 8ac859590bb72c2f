"""Exact local sensitivities of an optimum to a parameter of the NLP (cost weights, effort scale).

At a local optimum w* with multipliers, perturbing a parameter p moves the solution along

    [ H_FF   J_AF^T ] [ dw_F ]     [ d(grad_w f)/dp _F ]
    [ J_AF     0    ] [ dlam ] = - [        0          ]

(the KKT conditions differentiated): H the Hessian of the Lagrangian, F the variables not held
at a bound, A the equality constraints and the active inequalities (the constraints do not depend
on the cost's parameters). As sIPOPT does, the system actually solved is the interior point's own
KKT matrix at its final barrier parameter, where every bound and inequality enters through its
multiplier over its distance (so strongly active ones hold, inactive ones are free, and a
degenerate active set does not make the matrix singular); ``solve_kkt`` solves it. The objective's derivative is the envelope theorem's df/dp (f is
linear in every parameter, so the partial derivatives are exact differences). Reported
derivatives follow dw through the trajectory (CasADi forward mode of the outputs), then the
peaks' definition (the maxima of the interpolant between the points, ``transcription.outcomes.peak_of``).

Where the derivative does not exist, it is said, not printed as a number: a bound or an inequality
that is *weakly* active (at the bound with a near-zero multiplier: the active set changes under a
perturbation of either sign), or a peak whose interpolant has a rival local maximum within
0.1 % (the peak jumps between them).
"""
from __future__ import annotations

import casadi as ca
import numpy as np
import scipy.sparse as sp

import scipy.sparse.linalg as spla

from colloc_balance.problem import cost as cost_mod
from colloc_balance.solver.ipopt import DEFAULT_IPOPT
from colloc_balance.transcription.outcomes import peak_of

OBJ_SCALE = DEFAULT_IPOPT["obj_scaling_factor"]

#: dotted problem key -> name in cost.PARAMETER_NAMES
PARAMETERS = {"effort_scale": "s_mu", **{f"weights.{k}": k for k in ("k_x", "k_theta", "k_mu")},
              **{f"terminal_weights.{k}": k for k in ("k_xf", "k_vf", "k_af", "k_thetaf", "k_omegaf")}}
#: A bound (or inequality) is active when its multiplier (in the units of the scaled objective)
#: exceeds its distance from the bound (interior-point complementarity: one of the two is ~0), and
#: weakly active when both are below this (the active set may change either way)
WEAK_LIMIT = 1e-6
#: diagonal (multiplier / distance) above which a bound holds, and d (distance / multiplier)
#: above which an inequality is free, in the KKT solve
HOLD = 1e15
#: dual regularisation of the KKT solve when the exact matrix cannot be factorised, and the steps
#: of iterative refinement against the exact matrix (always taken)
DUAL_REGULARISATION = 1e-12
REFINEMENT_STEPS = 3
#: relative residual of the KKT solve above which no derivative is reported
KKT_RESIDUAL_LIMIT = 1e-6
#: a rival local maximum within this fraction of a peak makes the peak jump
PEAK_TIE = 1e-3


def _sparse(m: ca.DM) -> sp.csc_matrix:
    m = ca.DM(m)
    sparsity = m.sparsity()
    rows, cols = sparsity.get_triplet()
    return sp.csc_matrix((np.array(m.nonzeros()), (rows, cols)), shape=m.shape)


def _derivative_functions(ocp):
    """(grad_f, jac_g, hess_lag) of the OCP's NLP, as CasADi Functions."""
    if ocp.derivatives is not None:
        d = ocp.derivatives
        return d.grad_f, d.jac_g, d.hess_lag
    x, p, g, f = ocp.nlp["x"], ocp.nlp["p"], ocp.nlp["g"], ocp.nlp["f"]
    lf, lg = ca.MX.sym("lf"), ca.MX.sym("lg", g.shape[0])
    return (ca.Function("gf", [x, p], [f, ca.gradient(f, x)]), ca.Function("jg", [x, p], [g, ca.jacobian(g, x)]),
            ca.Function("hl", [x, p, lf, lg], [ca.triu(ca.hessian(lf * f + ca.dot(lg, g), x)[0])]))


def _classify(value: np.ndarray, lo: np.ndarray, hi: np.ndarray, lam: np.ndarray,
              obj_scale: float) -> tuple[np.ndarray, np.ndarray]:
    """(active, weakly active) masks of bounds lo <= value <= hi with multipliers ``lam``."""
    dist = _distance(value, lo, hi)
    z = np.abs(lam) * obj_scale
    bounded = np.isfinite(dist)
    active = bounded & (z > dist)
    weak = bounded & (np.maximum(z, np.maximum(dist, 0.0)) < WEAK_LIMIT)
    return active, weak


def _distance(value: np.ndarray, lo: np.ndarray, hi: np.ndarray) -> np.ndarray:
    """Distance from the nearer finite bound (inf without one)."""
    with np.errstate(invalid="ignore"):
        return np.minimum(np.where(np.isfinite(lo), value - lo, np.inf), np.where(np.isfinite(hi), hi - value, np.inf))


def solution_derivative(sol, name: str) -> dict:
    """dw/dp and the KKT bookkeeping for the parameter ``name`` (of cost.PARAMETER_NAMES)."""
    from colloc_balance.solver.ipopt import nlp_solution

    sol = nlp_solution(sol)  # the NLP's own multipliers (a whole-model reading of a half has none)
    ocp = sol.ocp
    i = cost_mod.PARAMETER_NAMES.index(name)
    p = np.array(ocp.parameters(sol.problem), float).ravel()
    w = np.asarray(sol.w, float).ravel()
    grad_f, jac_g, hess_lag = _derivative_functions(ocp)
    step = p[i] if p[i] != 0 else 1.0
    p2 = p.copy()
    p2[i] += step
    f1, g1 = (np.asarray(v, float).ravel() for v in grad_f(w, p))
    f2, g2 = (np.asarray(v, float).ravel() for v in grad_f(w, p2))
    df_dp = float(f2[0] - f1[0]) / step
    dgrad = (g2 - g1) / step
    _, J = jac_g(w, p)
    J = _sparse(J)
    Hu = _sparse(hess_lag(w, p, 1.0, sol.lam_g))
    H = (Hu + sp.triu(Hu, 1).T).tocsc()
    lam_x, lam_g = np.asarray(sol.lam_x, float).ravel(), np.asarray(sol.lam_g, float).ravel()
    lbw, ubw = np.asarray(ocp.lbw, float).ravel(), np.asarray(ocp.ubw, float).ravel()
    lbg, ubg = np.asarray(ocp.lbg, float).ravel(), np.asarray(ocp.ubg, float).ravel()
    obj_scale = float(sol.problem.solver.ipopt.get("obj_scaling_factor", OBJ_SCALE))
    fixed = lbw == ubw
    bnd_active, bnd_weak = _classify(w, lbw, ubw, lam_x, obj_scale)
    bnd_active &= ~fixed
    bnd_weak &= ~fixed
    equal = lbg == ubg
    gval = np.asarray(jac_g(w, p)[0], float).ravel()
    row_active, row_weak = _classify(gval, lbg, ubg, lam_g, obj_scale)
    row_active &= ~equal
    row_weak &= ~equal
    free = np.flatnonzero(~fixed)
    # the interior point's own KKT matrix at its last barrier parameter (as sIPOPT): bounds enter as
    # the diagonal multiplier / distance (huge when active, ~0 when not), inequality rows as
    # -distance / multiplier (a slack that is free when inactive); equalities exactly
    sigma_x = np.abs(lam_x[free]) / np.maximum(_distance(w, lbw, ubw)[free], 1e-300)
    d_g = np.where(equal, 0.0, _distance(gval, lbg, ubg) / np.maximum(np.abs(lam_g), 1e-300))
    sigma_x, d_g = np.minimum(sigma_x, 1e20), np.minimum(d_g, 1e20)
    Jf = J[:, free]
    K = sp.bmat([[H[free][:, free] + sp.diags(sigma_x), Jf.T], [Jf, -sp.diags(d_g)]], format="csc")
    rhs = np.concatenate([-dgrad[free], np.zeros(J.shape[0])])
    try:
        dw_f, lam = solve_kkt(H[free][:, free] + sp.diags(sigma_x), Jf.tocsr(), d_g, -dgrad[free])
        sol_k = np.concatenate([dw_f, lam])
        residual = float(np.linalg.norm(K @ sol_k - rhs) / max(np.linalg.norm(rhs), 1e-300))
    except RuntimeError:  # SuperLU: exactly singular
        dw_f, residual = np.zeros(len(free)), float("inf")
    ok = bool(np.isfinite(residual) and residual < KKT_RESIDUAL_LIMIT)
    dw = np.zeros_like(w)
    if ok:
        dw[free] = dw_f
    return {"dw": dw, "df_dp": df_dp, "ok": ok, "kkt_residual": residual,
            "active_bounds": int(bnd_active.sum()), "weak_bounds": int(bnd_weak.sum()),
            "active_inequalities": int(row_active.sum()), "weak_inequalities": int(row_weak.sum()),
            "dp": p2 - p, "step": step}


def _dm(a: sp.spmatrix) -> ca.DM:
    a = sp.csc_matrix(a)
    a.sum_duplicates()
    a.sort_indices()
    return ca.DM(ca.Sparsity(a.shape[0], a.shape[1], a.indptr.tolist(), a.indices.tolist()), a.data)


def solve_kkt(M: sp.spmatrix, J: sp.csr_matrix, d: np.ndarray, c: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """(x, lam) with [[M, J^T], [J, -diag(d)]] [x; lam] = [c; 0] (d = 0 on equality rows).

    Variables whose diagonal exceeds HOLD (bounds active to rounding) are held (x = 0), inequality
    rows with d > HOLD (inactive to rounding) and rows left on held variables only are dropped
    (lam = 0): exact to ~1/HOLD. The rest is factorised by SuperLU in a symmetric
    approximate-minimum-degree order (CasADi's AMD of |K| + |K|'), pivoting on the diagonal where
    it can: at 50 intervals ~20 s (scipy's default column ordering fills in 3x more and took 140 s)."""
    n, m = M.shape[0], J.shape[0]
    diag = M.diagonal()
    keep_x = np.flatnonzero(np.abs(diag) < HOLD)
    keep_r = np.flatnonzero(d < HOLD)
    keep_r = keep_r[np.diff(J[keep_r][:, keep_x].tocsr().indptr) > 0]  # rows on held variables only: 0 = 0
    Mk, Jk = M.tocsr()[keep_x][:, keep_x], J[keep_r][:, keep_x]
    K = sp.bmat([[Mk, Jk.T], [Jk, -sp.diags(d[keep_r])]], format="csc")
    K.sum_duplicates()
    pattern = (abs(K) + abs(K).T).tocsc()
    pattern.sort_indices()
    perm = np.array(ca.Sparsity(K.shape[0], K.shape[1], pattern.indptr.tolist(), pattern.indices.tolist()).amd())
    rhs = np.concatenate([c[keep_x], np.zeros(len(keep_r))])
    Kp = K[perm][:, perm].tocsc()
    try:
        lu = spla.splu(Kp, permc_spec="NATURAL", diag_pivot_thresh=0.01, options={"SymmetricMode": True})
    except RuntimeError:
        # a structurally rank-deficient set of active constraints (warm-started optima): factorise
        # with a tiny dual regularisation (as Ipopt's delta_c) and refine against the exact matrix
        reg = sp.diags(np.concatenate([np.zeros(len(keep_x)), np.full(len(keep_r), -DUAL_REGULARISATION)]))
        lu = spla.splu((K + reg)[perm][:, perm].tocsc(), permc_spec="NATURAL", diag_pivot_thresh=0.01,
                       options={"SymmetricMode": True})
    yp = lu.solve(rhs[perm])
    for _ in range(REFINEMENT_STEPS):  # iterative refinement on the exact (permuted) matrix
        yp = yp + lu.solve(rhs[perm] - Kp @ yp)
    y = np.empty_like(rhs)
    y[perm] = yp
    x, lam = np.zeros(n), np.zeros(m)
    x[keep_x] = y[:len(keep_x)]
    lam[keep_r] = y[len(keep_x):]
    # the held and dropped unknowns from their own rows (tiny, but they close the residual)
    ineq = np.setdiff1d(np.flatnonzero(d > 0), keep_r)
    lam[ineq] = (J[ineq] @ x) / d[ineq]
    held = np.setdiff1d(np.arange(n), keep_x)
    x[held] = (c[held] - M.tocsr()[held] @ x - J.T.tocsr()[held] @ lam) / diag[held]
    return x, lam


def _peak_derivative(t: np.ndarray, values: np.ndarray, rates: np.ndarray, dvalues: np.ndarray,
                     drates: np.ndarray, signed: int = 0) -> tuple[float, str]:
    """d/dp of the peak of the interpolant through ``values`` with ``rates`` at times ``t`` (s)
    (``outcomes.peak_of``): of max|.| (``signed`` 0), max(0, max) (+1) or max(0, -min) (-1); ``dvalues`` and
    ``drates`` are the samples' derivatives."""
    signs = (1, -1) if signed == 0 else (signed,)
    found = [(peak_of(t, s * values, s * rates), s) for s in signs]
    peak, s = max(found, key=lambda f: f[0].value)
    if signed and peak.value <= 0:
        return 0.0, "zero (no excursion in this direction)"
    rival = max([peak.rival] + [f.value for f, sg in found if sg != s])
    if rival >= peak.value * (1 - PEAK_TIE):
        return float("nan"), f"jumps: two maxima within {PEAK_TIE:.1%} (near t = {t[peak.k]:.3f} s and elsewhere)"
    return s * peak.derivative(dvalues, drates), "exact"


def parametric_sensitivity(sol, param: str) -> dict:
    """d(objective, cost terms, peaks)/d(param) at ``sol`` for a dotted problem key of PARAMETERS
    (per unit of the parameter, in the units of each figure)."""
    if param not in PARAMETERS:
        raise ValueError(f"exact sensitivities exist for the NLP's parameters {sorted(PARAMETERS)}, not {param!r}")
    from colloc_balance.solver.ipopt import nlp_solution

    sol = nlp_solution(sol)
    ocp = sol.ocp
    d = solution_derivative(sol, PARAMETERS[param])
    weak = d["weak_bounds"] + d["weak_inequalities"]
    note = ("ok" if d["ok"] and weak == 0 else
            f"KKT solve failed (relative residual {d['kkt_residual']:.1e}): no derivative" if not d["ok"] else
            f"{weak} bounds or inequalities weakly active: the active set may change, the derivatives are one-sided")
    out = {"parameter": param, "objective": d["df_dp"], "kkt_residual": d["kkt_residual"],
           "active_set": {"active_bounds": d["active_bounds"], "weak_bounds": d["weak_bounds"],
                          "active_inequalities": d["active_inequalities"],
                          "weak_inequalities": d["weak_inequalities"], "note": note}}
    p = np.array(ocp.parameters(sol.problem), float).ravel()
    nominal = ocp.outputs(sol.w, p)
    fwd = ocp.outputs.forward(1)
    seeds = fwd(sol.w, p, *nominal, d["dw"], d["dp"] / d["step"])
    dX, dsig, dterms = np.array(seeds[0]), np.array(seeds[3]), np.array(seeds[5]).ravel()
    if not d["ok"]:
        dX[:], dsig[:], dterms[:] = np.nan, np.nan, np.nan
    out["terms"] = {k: float(dterms[j]) for j, k in enumerate(ocp.term_names)}
    X, sig = np.array(nominal[0]), np.array(nominal[3])
    coords = list(ocp.model.coordinates)
    ix, ith = cost_mod.SIGNALS.index("x_cm"), cost_mod.SIGNALS.index("theta_rad")
    deg = 180 / np.pi
    ixd, iom = cost_mod.SIGNALS.index("xdot_cm_s"), cost_mod.SIGNALS.index("omega_rad_s")
    t, qd = sol.times, ocp.rows.qd
    peaks = {"com_cm": _peak_derivative(t, sig[ix], sig[ixd], dsig[ix], dsig[ixd]),
             "trunk_deg": _peak_derivative(t, deg * (sig[ith] - sig[ith, 0]), deg * sig[iom],
                                           deg * (dsig[ith] - dsig[ith, 0]), deg * dsig[iom])}
    for name, c, signed in (("hip_flexion_deg", "hip_flexion", 0), ("knee_flexion_deg", "knee_flexion", 0),
                            ("ankle_dorsiflexion_deg", "ankle_dorsiflexion", 1),
                            ("ankle_plantarflexion_deg", "ankle_dorsiflexion", -1)):
        j = coords.index(c)
        peaks[name] = _peak_derivative(t, deg * (X[j] - X[j, 0]), deg * X[qd][j], deg * (dX[j] - dX[j, 0]),
                                       deg * dX[qd][j], signed)
    out["peaks"] = {k: {"derivative": v if d["ok"] else float("nan"), "note": n if d["ok"] else note}
                    for k, (v, n) in peaks.items()}
    return out
