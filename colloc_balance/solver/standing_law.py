"""A linear delayed law that holds quiet standing: a search over the signed gains (formulation section 12).

The loop linearised at quiet standing, y' = A y + B K C y(t - tau) (``policy.standing_loop``: A, B the explicit
dynamics' df/dy and df/de, C the scaled sensed signals' derivative), is stable when its rightmost root lies left
of 0. The search minimises that root over the gains K (n_e x n_s, excitation per signal scale, |K| <=
``control.max_gain``) through the smoothed spectral abscissa (Vanbiervliet, Vandereycken, Michiels, Vandewalle
& Diehl, SIAM J Control Optim 48:2009): for a shift s right of every root,

    J(K; s) = trace(P),   (M - s I) P + P (M - s I)^T = -I,

with M the pseudo-spectral generator of the delayed loop (``policy.delayed_generator``). J is finite exactly
when every root lies left of s and smooth there (the spectral abscissa itself is not, where roots collide),
with dJ/dM = 2 Q P, Q the adjoint Lyapunov solution. Each round lowers s to just right of the current root and
takes 20 L-BFGS steps on log J, halving any step that would leave the region where J is finite. The rounds'
roots are not monotone; the law of the lowest one is returned.

This is a local search, not a proof: a root above 0 says only that none was found from the zero start. The
roots are re-checked on 24 Chebyshev nodes (the search uses ``nodes``, 6 by default: one Lyapunov pair of size
7 x 98 per evaluation on the sagittal model, ~1-2 s).

What it is for: ``control.standing_law`` adds such a law, fixed, to the optimised one. The ramp law is flat at
standing, so the loop there is then this law's, whatever gains the NLP chooses.
"""
from __future__ import annotations

import time
from dataclasses import dataclass
from pathlib import Path
from typing import Callable

import numpy as np
import scipy.linalg as sl
from threadpoolctl import threadpool_limits

from colloc_balance.transcription.feedback import law_context

#: Chebyshev nodes the found law's rightmost root is re-checked on (the search's own are fewer)
CHECK_NODES = 24


def rightmost_root(a, bk, c, tau_s: float, gains: np.ndarray, nodes: int) -> float:
    """Largest real part (1/s) of the delayed loop's roots for gains (n_e x n_s)."""
    from colloc_balance.verify.policy import delayed_generator

    return float(np.max(np.linalg.eigvals(delayed_generator(a, bk @ gains @ c, tau_s, nodes)).real))


def smoothed_abscissa(a, bk, c, tau_s: float, nodes: int, shift: float) -> Callable:
    """k_flat -> (log J, dlogJ/dk) of the smoothed spectral abscissa at shift ``shift`` (1/s); (inf, 0) where J
    is not finite (a root at or right of the shift). k_flat: the gains n_e x n_s, row-major."""
    from colloc_balance.verify.policy import delayed_generator

    n = a.shape[0]

    def value(k_flat: np.ndarray):
        gains = k_flat.reshape(bk.shape[1], c.shape[0])
        m = delayed_generator(a, bk @ gains @ c, tau_s, nodes)
        if np.max(np.linalg.eigvals(m).real) >= shift:
            return np.inf, np.zeros_like(k_flat)
        ms = m - shift * np.eye(len(m))
        p = sl.solve_continuous_lyapunov(ms, -np.eye(len(m)))
        q = sl.solve_continuous_lyapunov(ms.T, -np.eye(len(m)))
        j = float(np.trace(p))
        d_m = 2.0 * q @ p  # dJ/dM; K enters M only in the first block row, last block column: B K C
        grad = bk.T @ d_m[:n, nodes * n:] @ c.T
        return np.log(j), (grad / j).ravel()
    return value


def quasi_newton(value: Callable, k0: np.ndarray, bound: float, iterations: int, memory: int = 10) -> np.ndarray:
    """L-BFGS with a backtracking line search that halves any step into the region where J is infinite; the
    gains are clipped to [-bound, bound]."""
    k, (f, g) = k0.copy(), value(k0)
    s_hist, y_hist = [], []
    for _ in range(iterations):
        d = -g.copy()
        alphas = []
        for s_, y_ in reversed(list(zip(s_hist, y_hist))):
            rho = 1.0 / (y_ @ s_)
            alpha = rho * (s_ @ d)
            d -= alpha * y_
            alphas.append((rho, alpha, s_, y_))
        d *= (s_hist[-1] @ y_hist[-1]) / (y_hist[-1] @ y_hist[-1]) if s_hist else 0.01 / max(np.abs(d).max(), 1e-12)
        for rho, alpha, s_, y_ in reversed(alphas):
            d += s_ * (alpha - rho * (y_ @ d))
        if g @ d >= 0:  # not a descent direction: restart from a short gradient step
            d, s_hist, y_hist = -g * 0.01 / max(np.abs(g).max(), 1e-12), [], []
        t = 1.0
        while True:
            k_new = np.clip(k + t * d, -bound, bound)
            f_new, g_new = value(k_new)
            if f_new < f + 1e-4 * t * (g @ d):
                break
            t *= 0.5
            if t < 1e-8:
                return k
        s_, y_ = k_new - k, g_new - g
        if s_ @ y_ > 1e-12:
            s_hist, y_hist = (s_hist + [s_])[-memory:], (y_hist + [y_])[-memory:]
        k, f, g = k_new, f_new, g_new
    return k


@dataclass
class StandingLaw:
    gains: np.ndarray            # n_e x n_s, excitation per signal scale
    signals: tuple[str, ...]     # the law's sensed signals, in order
    rightmost_root_1_s: float    # re-checked on CHECK_NODES nodes
    open_loop_root_1_s: float    # quiet standing's own growth rate
    feedback_delay_s: float
    standing_min_activation: float | None
    rounds: int
    time_s: float
    gradient_check: tuple[float, float]  # (analytic, central difference) along a random direction

    @property
    def holds_standing(self) -> bool:
        return self.rightmost_root_1_s < 0.0

    #: what the law was found for (``law_context``): a file read for another context is refused
    context: dict | None = None

    def save(self, path: Path) -> None:
        """The .npz that ``control.standing_law`` reads."""
        np.savez(path, gains=self.gains, signals=np.array(self.signals), rightmost_root_1_s=self.rightmost_root_1_s,
                 open_loop_root_1_s=self.open_loop_root_1_s,
                 **{f"context_{k}": np.array(v) for k, v in (self.context or {}).items()})


def search_problem(problem):
    """The problem the search linearises: the same model, standing, signals and delay, with a linear law
    (signed gains) and no standing law of its own, on a 4-interval mesh (the mesh does not enter the standing
    loop)."""
    from dataclasses import replace

    c = replace(problem.control, rectification="none", standing_law=None)
    return replace(problem, control=c).with_intervals(4)


class StartLawError(ValueError):
    """The law a search was asked to go on from does not fit the problem."""


# BLAS on one thread: the search is eigenvalue problems of a few hundred to a few thousand rows, which a second
# thread only slows (benchmarks/notes/constants.md)
@threadpool_limits.wrap(limits=1)
def find_standing_law(problem, rounds: int = 10, nodes: int = 6, log=print,
                      start_law: str | Path | None = None) -> StandingLaw:
    """Search the signed gains of a linear law of ``problem``'s sensed signals for the lowest rightmost root of
    its loop at quiet standing (module docstring); ``log`` gets one line per round. ``start_law``: go on from the
    law in that file (one this search wrote for the same signals, model, standing and delay) instead of from zero
    gains."""
    from colloc_balance.transcription.ocp import build_ocp
    from colloc_balance.verify.policy import standing_loop

    if not problem.control.feedback:
        raise ValueError(f"{problem.file}: control.mode: a standing law is a feedback law (set mode: "
                         "delayed_feedback and its signals)")
    ocp = build_ocp(search_problem(problem))
    law = ocp.feedback
    a, b, c, _ = standing_loop(ocp)
    bk = b @ ocp.excitation_map
    bound = problem.control.max_gain
    tau = law.tau_s
    k = np.zeros(bk.shape[1] * c.shape[0])
    start = time.perf_counter()
    open_root = float(np.max(np.linalg.eigvals(a).real))
    root = open_root
    if start_law is not None:
        from colloc_balance.transcription.feedback import load_standing_law

        try:
            start_gains = load_standing_law(str(start_law), list(law.signal_names), bk.shape[1], problem, ocp.model)
        except ValueError as exc:
            raise StartLawError(str(exc)) from exc
        k = np.clip(start_gains, -bound, bound).ravel()
        root = rightmost_root(a, bk, c, tau, k.reshape(bk.shape[1], -1), nodes)
        log(f"standing law: going on from a law whose rightmost root is {root:+.3f} /s on {nodes} nodes")
    value = smoothed_abscissa(a, bk, c, tau, nodes, root + 1.0)
    d = np.random.default_rng(0).normal(size=k.size) * 1e-3
    for _ in range(10):  # a step that leaves the region where J is finite (a root past the shift) is halved
        check = (float(value(k)[1] @ d), float((value(k + d)[0] - value(k - d)[0]) / 2.0))
        if np.isfinite(check[1]):
            break
        d = d / 2.0
    log(f"standing law: quiet standing grows at {open_root:.3f} /s; {k.size} signed gains, delay {1e3 * tau:.0f} ms, "
        f"{nodes} Chebyshev nodes (gradient check {check[0]:.4e} against central difference {check[1]:.4e})")
    best_k, best_root = k.copy(), root
    for r in range(rounds):
        shift = root + max(0.5, 0.2 * abs(root))
        k = quasi_newton(smoothed_abscissa(a, bk, c, tau, nodes, shift), k, bound, 20)
        root = rightmost_root(a, bk, c, tau, k.reshape(bk.shape[1], -1), nodes)
        if root < best_root:
            best_k, best_root = k.copy(), root
        log(f"  round {r + 1:2d}/{rounds}: rightmost root {root:+.3f} /s, largest |gain| {np.max(np.abs(k)):.3f}, "
            f"{time.perf_counter() - start:.0f} s")
    # the rounds' roots are not monotone (each round minimises J at its own shift): the lowest one is kept
    gains = best_k.reshape(bk.shape[1], -1)
    final = rightmost_root(a, bk, c, tau, gains, CHECK_NODES)
    return StandingLaw(gains, tuple(law.signal_names), final, open_root, tau,
                       problem.delay.standing_min_activation, rounds, time.perf_counter() - start, check,
                       law_context(problem, ocp.model))
