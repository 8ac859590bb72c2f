"""trajectories.png: a case's CoM, trunk and joint angles, excitations and support, with its replays."""
from __future__ import annotations

from pathlib import Path

import numpy as np

from colloc_balance.verify.checks import Checks


def plot(sol, checks: Checks | None, path: Path) -> None:
    """Trajectories (collocation, stabilised replay, open-loop replay), the largest excitations and
    the feedback correction the stabilised replay needed."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    model = sol.ocp.model
    t = sol.times
    idx = {c: i for i, c in enumerate(model.coordinates)}
    replay = "policy replay" if sol.ocp.feedback is not None else "stabilised replay"
    runs = [] if checks is None else [(replay, checks.stabilised, "r--"),
                                      ("open-loop replay", checks.open_loop, "c:")]
    fig, axes = plt.subplots(4, 2, figsize=(11, 11.5), sharex=True)
    panels = [("CoM rel. platform, x (cm)", sol.signals["x_cm"], lambda r: r.signals["x_cm"]),
              ("trunk angle (deg)", np.degrees(sol.signals["theta_rad"]), lambda r: np.degrees(r.signals["theta_rad"]))]
    for c, label in [("hip_flexion", "hip flexion (deg)"), ("knee_flexion", "knee flexion (deg)"),
                     ("ankle_dorsiflexion", "ankle dorsiflexion (deg)")]:
        i = idx[c] if c in idx else idx[f"{c}_r"]  # 3D models: the right leg
        panels.append((label + ("" if c in idx else ", right"), np.degrees(sol.q[i]),
                       lambda r, i=i: np.degrees(r.states[i])))
    for ax, (label, y, of_run) in zip(axes.flat, panels):
        ax.plot(t, y, "k-", label="collocation")
        for name, run, style in runs:
            ax.plot(t, of_run(run), style, label=name)
        ax.set_ylabel(label)
        ax.grid(alpha=0.3)
    lo = [np.nanmin(y) for _, y, _ in panels]
    hi = [np.nanmax(y) for _, y, _ in panels]
    for ax, a, b in zip(axes.flat, lo, hi):  # keep the scale of the optimum: the open-loop replay diverges
        pad = 0.25 * (b - a) + 1e-6
        ax.set_ylim(a - pad, b + pad)
    axes.flat[0].legend(fontsize=8)
    ax = axes.flat[5]
    order = np.argsort(-np.max(sol.excitations, axis=1))[:8]
    for j in order:
        ax.plot(t, sol.excitations[j], label=model.muscles[j].name)
    ax.set_ylabel("excitation (-)")
    ax.legend(fontsize=7, ncol=2)
    ax.grid(alpha=0.3)
    ax = axes.flat[6]
    if checks is not None:
        stab = checks.stabilised
        corr = np.abs(stab.tracking.correction_accepted)
        ax.semilogy(stab.tracking.t_accepted, np.maximum(np.max(corr, axis=0), 1e-6), "r-", lw=0.8,
                    label="largest |K dy| over excitations")
        ax.axhline(sol.problem.acceptance["max_feedback_correction"], color="k", ls="--", lw=0.8, label="limit")
        ax.legend(fontsize=7)
    ax.set_ylabel("feedback correction (-)")
    ax.grid(alpha=0.3, which="both")
    ax = axes.flat[7]
    ax.plot(t, sol.extra["reaction_y_N"], "k-", label="vertical")
    ax.plot(t, sol.extra["reaction_x_N"], "b-", label="horizontal")
    if model.is_3d:
        for f in model.feet:
            ax.plot(t, sol.extra[f"{f.body}_fy_N"], lw=0.8, label=f"vertical, {f.body}")
    ax.set_ylabel("platform reaction (N)")
    ax.legend(fontsize=7)
    ax.grid(alpha=0.3)
    for ax in axes[-1]:
        ax.set_xlabel("time (s)")
    fig.suptitle(f"{sol.problem.case}: k_x={sol.problem.weights['k_x']:g}, k_theta={sol.problem.weights['k_theta']:g}, "
                 f"k_mu={sol.problem.weights['k_mu']:g}  ({sol.status})")
    fig.tight_layout()
    fig.savefig(path, dpi=110)
    plt.close(fig)
