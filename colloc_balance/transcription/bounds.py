"""Simple bounds of the decision vector and the default guess: joint ranges, speeds, tendon forces, multipliers,
excitations, and the start state."""
from __future__ import annotations

import math

import numpy as np

from colloc_balance.dynamics.system import Dynamics
from colloc_balance.dynamics.state import ControlRows, StateRows
from colloc_balance.model.model import Model
from colloc_balance.problem.problem import Problem
from colloc_balance.transcription.layout import Layout, multiplier_scales


#: Default joint bounds (deg): the path-fit box (knee 5 deg past straight for hyperextension).
DEFAULT_JOINT_BOUNDS_DEG = {"ankle_dorsiflexion": (-40.0, 30.0), "knee_flexion": (-5.0, 90.0),
                            "hip_flexion": (-30.0, 90.0)}


SPEED_BOUND_RAD_S = 20.0


ACCEL_BOUND_RAD_S2 = 500.0


TENDON_FORCE_BOUNDS = (0.0, 5.0)


TENDON_RATE_BOUND = 200.0


def state_bounds(problem: Problem, model: Model, elastic: bool, x_start: np.ndarray, n_pts: int,
                  free_constant: bool) -> tuple[np.ndarray, np.ndarray]:
    """(lower, upper) physical bounds of X (n_x x n_pts): joint ranges (3D models: the model's
    ranges, the path-fit box; m for translations), speeds, activations, tendon forces; the initial
    state (``x_start``: quiet standing, or off balance with ``start_offset_deg``); the semi-static end
    (every joint speed within ``acceptance.joint_speed_deg_s`` at the last point; m/s for the pelvis
    translations, the same number)."""
    n_q = model.n_q
    n_x = len(x_start)
    lo_x, hi_x = np.zeros((n_x, n_pts)), np.zeros((n_x, n_pts))
    for i, (c, j) in enumerate(zip(model.coordinates, model.joints)):
        default = j.range_rad if model.is_3d else \
            tuple(math.radians(v) for v in DEFAULT_JOINT_BOUNDS_DEG.get(c, (-90.0, 90.0)))
        lo, hi = problem.bounds.joints_rad.get(c, default)
        lo_x[i], hi_x[i] = lo, hi
    r = StateRows.of(model, elastic)
    lo_x[r.qd], hi_x[r.qd] = -SPEED_BOUND_RAD_S, SPEED_BOUND_RAD_S
    lo_x[r.a], hi_x[r.a] = problem.bounds.activation
    if elastic:
        lo_x[r.ft], hi_x[r.ft] = TENDON_FORCE_BOUNDS
    end_speed = math.radians(problem.acceptance["joint_speed_deg_s"])
    lo_x[r.qd, -1], hi_x[r.qd, -1] = -end_speed, end_speed
    fixed = slice(0, 2 * n_q) if free_constant else slice(None)  # free_constant: activations free at t0
    lo_x[fixed, 0] = hi_x[fixed, 0] = x_start[fixed]
    return lo_x, hi_x


#: Bound of every feet multiplier, in its own scale (``multiplier_scales``): 5 body weights.
MULTIPLIER_BOUND = 5.0


def control_bounds(model: Model, elastic: bool, n_u: int, n_pts: int,
                    free_constant: bool) -> tuple[np.ndarray, np.ndarray]:
    """(lower, upper) physical bounds of U: tendon-force rates, feet multipliers and joint
    accelerations; with a free constant delay excitation the start is static (no acceleration, no
    tendon-force change)."""
    lam = multiplier_scales(model)[:, None] * MULTIPLIER_BOUND
    r = ControlRows(model.n_q, model.n_muscles, len(lam), elastic)
    lo_u, hi_u = np.zeros((n_u, n_pts)), np.zeros((n_u, n_pts))
    lo_u[r.dft], hi_u[r.dft] = -TENDON_RATE_BOUND, TENDON_RATE_BOUND
    lo_u[r.lam], hi_u[r.lam] = -lam, lam
    lo_u[r.qdd], hi_u[r.qdd] = -ACCEL_BOUND_RAD_S2, ACCEL_BOUND_RAD_S2
    if free_constant:  # the start is static: no tendon-force change, no acceleration
        lo_u[r.dft, 0] = hi_u[r.dft, 0] = 0.0
        lo_u[r.qdd, 0] = hi_u[r.qdd, 0] = 0.0
    return lo_u, hi_u


#: Bounds of the spline's B-spline coefficients: a safeguard only (the bounds of every point's excitation hold the
#: spline; on 50 intervals 7 points fall on each of its 0.1 s pieces, so it cannot run away between them).
SPLINE_COEFFICIENT_BOX = (-10.0, 10.0)


def excitation_bounds(problem: Problem, n_m: int, n_e_cols: int, spline: bool) -> tuple:
    """(lower, upper) of the free excitations and of the constant delay excitation. Spline: the points'
    excitations bounded like free ones, which hold the spline; its coefficients only within a wide safeguard
    (``SPLINE_COEFFICIENT_BOX``: a box of [-1, 2] bound at the optima of set1_com and set2_cond4, where one
    coefficient went to 2.0 with every knot value inside [0.01, 0.98])."""
    lo_a, hi_a = problem.bounds.activation
    lo_e, hi_e = np.full((n_m, n_e_cols), lo_a), np.full((n_m, n_e_cols), hi_a)
    if spline:
        n_c = problem.excitation.knots - 1
        lo_e[:, :n_c], hi_e[:, :n_c] = SPLINE_COEFFICIENT_BOX
    return lo_e, hi_e, np.full(n_m, lo_a), np.full(n_m, hi_a)


def bounds_and_guess(problem: Problem, model: Model, dyn: Dynamics, standing, e_stand: np.ndarray, layout: Layout,
                      x_scale: np.ndarray, u_scale: np.ndarray, knot_times,
                      law) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """(lbw, ubw, w0): the decision vector's bounds and the initial guess, quiet standing held at every point (the
    first state ``start_offset_deg`` off it when asked; 3D: the standing feet reactions; ``e_stand``: the free
    excitations' standing values)."""
    elastic = problem.tendon == "elastic"
    n_q, n_m, n_pts = model.n_q, model.n_muscles, layout.n_pts
    n_e, n_e_cols, free_constant = layout.n_m, layout.n_e_cols, layout.free_constant
    x_stand = standing.state(elastic)
    x_start = start_state(problem, model, x_stand)
    lo_x, hi_x = state_bounds(problem, model, elastic, x_start, n_pts, free_constant)
    outside = (x_start < lo_x[:, 1]) | (x_start > hi_x[:, 1])
    if np.any(outside[:n_q]):
        raise ValueError(f"{problem.file}: start_offset_deg puts {model.coordinates[int(np.argmax(outside))]} "
                         "outside its joint bounds; choose a smaller offset")
    lo_u, hi_u = control_bounds(model, elastic, len(u_scale), n_pts, free_constant)
    lo_e, hi_e, lo_ec, hi_ec = excitation_bounds(problem, n_e, n_e_cols, knot_times is not None)
    sx, su = x_scale[:, None], u_scale[:, None]
    lo_g, hi_g = law.gain_bounds() if law else (None, None)
    big = np.full(layout.n_sensed, np.inf)  # the sensed signals are free (defined by their rows)
    ff_bound = np.full(layout.n_feedforward, FEEDFORWARD_BOUND)
    lbw = layout.pack(lo_x / sx, lo_u / su, lo_e, lo_ec, lo_g, -big, -ff_bound)
    ubw = layout.pack(hi_x / sx, hi_u / su, hi_e, hi_ec, hi_g, big, ff_bound)
    u_stand = np.zeros(len(u_scale))
    if model.is_3d:  # the standing feet reactions
        k = n_m if elastic else 0
        u_stand[k:k + dyn.n_c] = standing.multipliers
    x_guess = np.tile(x_stand[:, None], (1, n_pts))
    x_guess[:, 0] = x_start
    w0 = layout.pack(x_guess / sx, np.tile(u_stand[:, None], (1, n_pts)) / su,
                     np.tile(e_stand[:, None], (1, n_e_cols)), e_stand, law.gain_guess() if law else None,
                     np.zeros(layout.n_sensed), np.zeros(layout.n_feedforward))
    return lbw, ubw, w0


def start_state(problem: Problem, model: Model, x_stand: np.ndarray) -> np.ndarray:
    """The state at the window start: quiet standing, with ``start_offset_deg`` added to the posture (at rest,
    the muscles' activations and tendon forces as in quiet standing)."""
    x = x_stand.copy()
    for c, v in problem.start_offset_rad.items():
        x[list(model.coordinates).index(c)] += v
    return x


#: Bound of every feedforward term (excitation units): a term can take an excitation anywhere in [0, 1].
FEEDFORWARD_BOUND = 1.0
