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
