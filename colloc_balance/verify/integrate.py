"""Radau integration of the explicit dynamics for every replay: a step that meets singular dynamics is a failed
integration, reported like any other, not an exception."""
from __future__ import annotations

from types import SimpleNamespace

import numpy as np
from scipy.integrate import solve_ivp


def radau(rhs, span: tuple[float, float], y0: np.ndarray, **options):
    """``solve_ivp(rhs, span, y0, method="Radau", **options)``; overflow in rejected trial steps is ignored (a
    diverging replay is judged by its caller). A replay gone far off can reach a posture where the dynamics cannot
    be solved (a singular mass or constraint matrix) or are not finite: the result then has ``success`` False and a
    message."""
    try:
        with np.errstate(over="ignore"):
            return solve_ivp(rhs, span, y0, method="Radau", **options)
    except np.linalg.LinAlgError as exc:
        return SimpleNamespace(success=False, message=f"the dynamics are singular there ({exc})", y=None, t=None)
    except ValueError as exc:  # the implicit steps' solves check their inputs: the dynamics gave inf or NaN
        if "infs or NaNs" not in str(exc):
            raise
        return SimpleNamespace(success=False, message="the dynamics are not finite there (a state or its rate is "
                               "inf or NaN)", y=None, t=None)


def radau_piece(rhs, jac, span: tuple[float, float], y0: np.ndarray, rtol: float, atol: float,
                t_report: np.ndarray, y_report: np.ndarray) -> tuple:
    """One piece of a piecewise replay: ``radau`` over ``span`` (s) from ``y0`` with dense output, written into
    ``y_report`` at the report times inside the piece. Returns (result, None), or (result, the failure message)."""
    a, b = span
    res = radau(rhs, (a, b), y0, jac=jac, rtol=rtol, atol=atol, dense_output=True)
    if not res.success:
        return res, f"integration failed at t = {a:.3f} s: {res.message}"
    inside = (t_report >= a - 1e-12) & (t_report <= b + 1e-12)
    if np.any(inside):
        y_report[:, inside] = res.sol(t_report[inside])
    return res, None
