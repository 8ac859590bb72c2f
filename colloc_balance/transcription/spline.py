"""The study's excitation model: a not-a-knot cubic spline through K equally spaced knots, in a local basis.

The not-a-knot cubic spline through K knots t_0 < ... < t_{K-1} has a continuous third derivative at t_1
and t_{K-2}, so those two are not breakpoints: it is the C^2 cubic spline whose breakpoints are the knots
without the second and the second-to-last (K - 3 pieces, dimension K). The clamped cubic B-splines on
those breakpoints span exactly that space, and each is non-zero over at most 4 pieces, so the excitation
at any time depends on at most 4 coefficients (the dense not-a-knot basis in knot values reaches every
point from every knot). The transcription's variables are therefore the B-spline coefficients c (one row
per excitation): e(t) = sum_j c_j B_j(t). Clamped, B_0(t_0) = 1 and every other B_j(t_0) = 0, so c_0 is
the excitation at the delay's end, which is the delay-phase excitation and not a variable; the knot values
that the study's spline interpolates are v = A c with A = [B_j(t_i)] (invertible), reported with every
solution (formulation section 5).
"""
from __future__ import annotations

import numpy as np
from scipy.interpolate import BSpline

DEGREE = 3


def breakpoints(knot_times: np.ndarray) -> np.ndarray:
    """The spline's breakpoints (s): the knots without the second and the second-to-last."""
    k = np.asarray(knot_times, float)
    if len(k) < 4:
        raise ValueError(f"a cubic spline needs at least 4 knots, got {len(k)}")
    return np.r_[k[0], k[2:-2], k[-1]]


def knot_vector(knot_times: np.ndarray) -> np.ndarray:
    """The clamped B-spline knot vector (s) on ``breakpoints``: the ends repeated DEGREE + 1 times."""
    b = breakpoints(knot_times)
    return np.r_[[b[0]] * DEGREE, b, [b[-1]] * DEGREE]


def design_matrix(knot_times: np.ndarray, t: np.ndarray) -> np.ndarray:
    """B (len(t) x K) with e(t) = B @ c; at most 4 non-zeros a row. ``t`` inside [t_0, t_{K-1}] (s)."""
    knot_times = np.asarray(knot_times, float)
    t = np.clip(np.asarray(t, float), knot_times[0], knot_times[-1])
    return BSpline.design_matrix(t, knot_vector(knot_times), DEGREE).toarray()


def knot_values(knot_times: np.ndarray, coefficients: np.ndarray) -> np.ndarray:
    """The values at the knots (rows x K) of the splines with these coefficients (rows x K)."""
    return np.asarray(coefficients, float) @ design_matrix(knot_times, knot_times).T


def coefficients_through(knot_times: np.ndarray, values: np.ndarray) -> np.ndarray:
    """The coefficients (rows x K) of the not-a-knot splines through these knot values (rows x K)."""
    a = design_matrix(knot_times, knot_times)
    return np.linalg.solve(a, np.asarray(values, float).T).T


def spline_function(knot_times: np.ndarray, coefficients: np.ndarray) -> BSpline:
    """The splines (rows of ``coefficients``) as one callable t (s) -> (rows,) for a scalar t, (len(t), rows) for
    an array; nan outside [t_0, t_{K-1}]."""
    c = np.asarray(coefficients, float)
    return BSpline(knot_vector(knot_times), c.T, DEGREE, extrapolate=False, axis=0)
