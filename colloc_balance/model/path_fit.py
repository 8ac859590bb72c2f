"""Polynomial musculotendon-length fits (numpy only, no CasADi, no OpenSim).

A path is l(q) = sum_k c_k prod_j q_j^e_kj over the coordinates the muscle spans
(q in rad, l in m). The moment arm is never fitted separately: it is the exact
derivative r_j = -dl/dq_j of the same polynomial. The fit uses OpenSim's lengths
and OpenSim's moment arms together (weighted least squares), so both errors are
controlled.
"""
from __future__ import annotations

import itertools
import math
from dataclasses import dataclass

import numpy as np

from colloc_balance.model import least_squares

#: Accuracy targets of the path fit (mm): every muscle's length RMS and moment-arm RMS error.
LENGTH_RMS_TARGET_MM = 1.0
MOMENT_ARM_RMS_TARGET_MM = 2.0
#: A degree is accepted once both validation RMS errors are below this fraction of the targets,
#: which leaves margin for the kinks of conditional/moving path points between samples.
SELECT_FRACTION = 0.5
#: A fitted term that never reaches this length (m) over the fitted postures is the round-off of an exact zero (a
#: monomial the muscle's path does not contain), written as 0.
ROUNDOFF_M = 1e-15
#: Highest total degree tried, by number of spanned coordinates.
MAX_DEGREE = {0: 0, 1: 9, 2: 8, 3: 6, 4: 6}


def monomial_exponents(n_coords: int, degree: int) -> list[tuple[int, ...]]:
    """All exponent tuples of total degree <= degree, in a fixed (graded) order."""
    if n_coords == 0:
        return [()]
    out = []
    for total in range(degree + 1):
        for e in itertools.product(range(total + 1), repeat=n_coords):
            if sum(e) == total:
                out.append(e)
    return out


def evaluate(q: np.ndarray, exponents, coefficients) -> np.ndarray:
    """l(q) for q of shape (N, n) (rad); returns shape (N,) (m)."""
    return least_squares.matvec(design_matrix(np.atleast_2d(q), exponents), coefficients)


def design_matrix(q: np.ndarray, exponents) -> np.ndarray:
    """Columns prod_j q_j^e_kj, shape (N, n_terms)."""
    n = q.shape[0]
    cols = []
    for e in exponents:
        col = np.ones(n)
        for j, p in enumerate(e):
            if p:
                col = col * least_squares.int_power(q[:, j], p)
        cols.append(col)
    return np.stack(cols, axis=1)


def gradient_matrix(q: np.ndarray, exponents, j: int) -> np.ndarray:
    """Columns d/dq_j prod_i q_i^e_ki, shape (N, n_terms)."""
    n = q.shape[0]
    cols = []
    for e in exponents:
        if e[j] == 0:
            cols.append(np.zeros(n))
            continue
        col = np.full(n, float(e[j]))
        for i, p in enumerate(e):
            pi = p - 1 if i == j else p
            if pi:
                col = col * least_squares.int_power(q[:, i], pi)
        cols.append(col)
    return np.stack(cols, axis=1)


def moment_arms(q: np.ndarray, exponents, coefficients) -> np.ndarray:
    """r_j = -dl/dq_j (m), shape (N, n)."""
    q = np.atleast_2d(q)
    c = np.asarray(coefficients)
    return np.stack([-least_squares.matvec(gradient_matrix(q, exponents, j), c) for j in range(q.shape[1])], axis=1)


@dataclass
class FitResult:
    degree: int
    exponents: list[tuple[int, ...]]
    coefficients: np.ndarray
    rms_length_mm: float
    max_length_mm: float
    rms_moment_arm_mm: float
    max_moment_arm_mm: float

    @property
    def meets_targets(self) -> bool:
        return (self.rms_length_mm < LENGTH_RMS_TARGET_MM
                and self.rms_moment_arm_mm < MOMENT_ARM_RMS_TARGET_MM)


def fit_degree(q: np.ndarray, length: np.ndarray, arms: np.ndarray, degree: int,
               arm_weight: float = 1.0) -> tuple[list[tuple[int, ...]], np.ndarray]:
    """Least squares on lengths (m) and moment arms (m) jointly; returns (exponents, coefficients)."""
    exps = monomial_exponents(q.shape[1], degree)
    rows = [design_matrix(q, exps)]
    rhs = [length]
    for j in range(q.shape[1]):
        rows.append(arm_weight * gradient_matrix(q, exps, j))
        rhs.append(-arm_weight * arms[:, j])
    # the coefficients are written into the model file, whose text is hashed: the same bits on every machine
    coef = least_squares.solve(np.vstack(rows), np.concatenate(rhs))
    largest_term_m = np.max(np.abs(rows[0]), axis=0) * np.abs(coef)
    coef[largest_term_m < ROUNDOFF_M] = 0.0
    return exps, coef


def errors_mm(q, length, arms, exps, coef) -> tuple[float, float, float, float]:
    """(rms length, max length, rms moment arm, max moment arm) errors in mm."""
    dl = (evaluate(q, exps, coef) - length) * 1e3
    if q.shape[1]:
        dr = (moment_arms(q, exps, coef) - arms) * 1e3
        rms_r, max_r = _rms(dr.ravel()), float(np.max(np.abs(dr)))
    else:
        rms_r = max_r = 0.0
    return _rms(dl), float(np.max(np.abs(dl))), rms_r, max_r


def _rms(x: np.ndarray) -> float:
    # the errors are written into the model file and choose the degree: the same bits on every machine
    return math.sqrt(least_squares.dot(x, x) / x.size)


def worst_coordinate_rms_mm(q, arms, exps, coef) -> float:
    """Largest per-coordinate moment-arm RMS error (mm)."""
    if not q.shape[1]:
        return 0.0
    dr = (moment_arms(q, exps, coef) - arms) * 1e3
    return max(_rms(dr[:, j]) for j in range(dr.shape[1]))


def fit_path(q_fit, l_fit, r_fit, q_val, l_val, r_val, per_coordinate: bool = False,
             max_degree: dict | None = None) -> FitResult:
    """Lowest total degree whose validation errors are below half the targets (else the best one tried).

    ``q_*`` (N, n) rad, ``l_*`` (N,) m, ``r_*`` (N, n) m (moment arms = -dl/dq). ``per_coordinate``:
    the moment-arm criterion is the worst coordinate's RMS (otherwise the RMS over all coordinates);
    ``max_degree``: highest degree by number of coordinates (default ``MAX_DEGREE``).
    """
    n = q_fit.shape[1]
    best: FitResult | None = None
    for degree in range(1 if n else 0, (max_degree or MAX_DEGREE)[n] + 1):
        exps, coef = fit_degree(q_fit, l_fit, r_fit, degree)
        res = FitResult(degree, exps, coef, *errors_mm(q_val, l_val, r_val, exps, coef))
        if per_coordinate:
            res.rms_moment_arm_mm = worst_coordinate_rms_mm(q_val, r_val, exps, coef)
        score = res.rms_length_mm / LENGTH_RMS_TARGET_MM + res.rms_moment_arm_mm / MOMENT_ARM_RMS_TARGET_MM
        if best is None or score < (best.rms_length_mm / LENGTH_RMS_TARGET_MM
                                    + best.rms_moment_arm_mm / MOMENT_ARM_RMS_TARGET_MM):
            best = res
        if n == 0 or (res.rms_length_mm < SELECT_FRACTION * LENGTH_RMS_TARGET_MM
                      and res.rms_moment_arm_mm < SELECT_FRACTION * MOMENT_ARM_RMS_TARGET_MM):
            return res
    assert best is not None
    return best
