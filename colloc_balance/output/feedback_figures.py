"""What a delayed-feedback case adds to its folder: the gains (gains.csv, gains.png: muscle by signal
direction), each excitation split into the contributions of the sensed signals (and of the feedforward
term, when the problem has one) over time (feedback_contributions.png, and columns of
feedback_contributions.csv), and summary.json's ``control``.

Gains are reported per signal scale (the NLP's own units: excitation per 1 cm, 10 cm/s, 100 cm/s^2,
5 deg, 50 deg/s) and in problem-file units (excitation per cm, cm/s, cm/s^2, deg, deg/s)."""
from __future__ import annotations

import csv
from pathlib import Path

import numpy as np

from colloc_balance.problem.control import edge_unit, signal_scale
from colloc_balance.solver.refinement_rules import free_node_columns
from colloc_balance.transcription.feedback import solution_source
from colloc_balance.verify.policy import closed_loop_standing, frozen_loop, standing_stability


def gain_matrix(sol) -> np.ndarray:
    """G (n_e x directions), excitation per signal scale."""
    law = sol.ocp.feedback
    return np.asarray(law.gain_matrix(np.asarray(sol.ocp.layout.gains(sol.w), float)))


def row_names(sol) -> list[str]:
    """The muscle (or muscle pair, identical legs) of each free excitation row."""
    ocp = sol.ocp
    emap = ocp.excitation_map if ocp.excitation_map is not None else np.eye(ocp.model.n_muscles)
    return [ocp.model.muscles[int(j)].name for j in np.argmax(emap, axis=0)]


def per_edge_unit(direction: str) -> tuple[str, float]:
    """(unit text, factor) turning a gain per signal scale into a gain per problem-file unit."""
    signal = direction.rstrip("+-")
    unit, si_to_edge = edge_unit(signal)
    return f"1/({unit})", 1.0 / (signal_scale(signal) * si_to_edge)


def part_names(sol) -> list[str]:
    """Names of the parts of an excitation above quiet standing: the sensed signals, then ``feedforward`` when
    the problem has a feedforward term."""
    ocp = sol.ocp
    return list(ocp.feedback.signal_names) + (["feedforward"] if ocp.layout.n_feedforward else [])


def contributions(sol) -> tuple[np.ndarray, np.ndarray]:
    """(node times s, n_e x n_parts x nodes): each signal's part of the excitation above quiet standing, and
    the feedforward term's as the last part when there is one (``part_names``)."""
    ocp = sol.ocp
    law = ocp.feedback
    parts = law.contributions(np.asarray(ocp.layout.gains(sol.w), float), solution_source(sol))
    if ocp.layout.n_feedforward:
        ff = np.asarray(ocp.layout.feedforward(np.asarray(sol.w, float)), float)
        parts = np.concatenate([parts, ff[:, None, :]], axis=1)
    return law.node_times_s, parts


def active_directions(law, signals_at_points: np.ndarray) -> np.ndarray:
    """Mask (n_dir) of the gain columns whose delayed, rectified signal is nonzero at some law node of this
    trajectory. A gain on any other column never acts on it, so the optimum does not determine it (Ipopt's
    barrier leaves it near the middle of its bounds), though a replay on another profile could use it."""
    r = law.directions(law.delayed_scaled(np.asarray(signals_at_points, float)))
    return np.any(np.abs(r) > 0.0, axis=1)


def control_summary(sol) -> dict:
    """summary.json's ``control`` block."""
    ocp = sol.ocp
    law = ocp.feedback
    if law is None:
        return {"mode": "open_loop"}
    c = law.control
    g = gain_matrix(sol)
    names = row_names(sol)
    dirs = law.column_names
    lo, hi = ocp.problem.bounds.activation
    e_nodes = sol.excitations[:, ocp.scheme.node_columns(len(ocp.nodes))[free_node_columns(ocp)]]
    t, parts = contributions(sol)
    share = np.sum(np.abs(parts), axis=(0, 2))
    parts_named = part_names(sol)
    active = active_directions(law, solution_source(sol))
    shown = np.where(active[None, :], np.abs(g), -1.0)  # the largest gains among the columns that acted
    out = {
        "mode": c.mode, "feedback_delay_s": law.tau_s, "signals": list(c.signals), "gains": c.gains,
        "synergies": c.synergies, "rectification": c.rectification, "rectification_width": c.rectification_width, "max_gain": c.max_gain,
        "sensed_signals": list(law.signal_names),
        "gain_signals": list(c.gain_signal_names(law.rotational)),  # what the optimised gains read
        "signal_scales_si": {s: signal_scale(s) for s in law.signal_names},
        "n_gain_variables": int(law.n_gains),
        "gains_per_scale": {n: dict(zip(dirs, map(float, row))) for n, row in zip(names, g)},
        "largest_gains": [{"muscle": names[i], "direction": dirs[j], "per_scale": float(g[i, j]),
                           "per_unit": float(g[i, j] * per_edge_unit(dirs[j])[1]), "unit": per_edge_unit(dirs[j])[0]}
                          for i, j in zip(*np.unravel_index(np.argsort(-shown, axis=None)[:10], g.shape))
                          if shown[i, j] > 0],
        "inactive_directions": [d for d, a in zip(dirs, active) if not a],
        "undetermined_gains": (int(np.sum(~active[law.gain_columns])) * g.shape[0] if c.gains == "per_muscle"
                               else None),
        "gains_at_upper_bound": int(np.sum(np.abs(g) >= c.max_gain * (1 - 1e-6))) if c.gains == "per_muscle" else None,
        "nonzero_gains": int(np.sum(np.abs(g) > 1e-4)),
        "signal_share": {s: float(v / max(share.sum(), 1e-300)) for s, v in zip(parts_named, share)},
        "excitation_nodes_at_lower_bound": float(np.mean(e_nodes <= lo + 1e-6)),
        "excitation_nodes_at_upper_bound": float(np.mean(e_nodes >= hi - 1e-6)),
        "start": dict(getattr(sol, "start", {}) or {}) or c.start,
        "feedforward": c.feedforward,
        "standing_stability": {**standing_stability(ocp, law.tau_s),
                               "closed_loop": closed_loop_standing(ocp, np.asarray(ocp.layout.gains(sol.w)))},
        "frozen_loop": frozen_loop(sol),
    }
    if c.gain_weight > 0:
        out["gain_weight"] = c.gain_weight
        out["gain_price_term"] = float(sol.terms.get("gain_price", float("nan")))
    if ocp.layout.n_feedforward:
        out["feedforward_weight"] = c.feedforward_weight
        out["feedforward_effort_term"] = float(sol.terms.get("feedforward", float("nan")))
    return out


def gains_csv_header(dirs: list[str]) -> list[str]:
    """Columns of gains.csv: muscle, each direction per signal scale, then per problem-file unit
    (e.g. ``com_velocity+_per_cm_per_s``: excitation per cm/s)."""
    def unit(d: str) -> str:
        return per_edge_unit(d)[0][3:-1].replace("/", "_per_").replace("^", "")  # "1/(cm/s^2)" -> "cm_per_s2"

    return ["muscle"] + [f"{d}_per_scale" for d in dirs] + [f"{d}_per_{unit(d)}" for d in dirs]


def write_gains_csv(path: Path, sol) -> None:
    """gains.csv: one row per muscle, per-scale and per-unit columns for every signal direction."""
    g = gain_matrix(sol)
    dirs = sol.ocp.feedback.column_names
    with path.open("w", newline="") as fh:
        w = csv.writer(fh)
        w.writerow(gains_csv_header(dirs))
        for name, row in zip(row_names(sol), g):
            w.writerow([name] + [f"{v:.6g}" for v in row] + [f"{v * per_edge_unit(d)[1]:.6g}" for v, d in zip(row, dirs)])


def contribution_columns(sol) -> tuple[list[str], np.ndarray]:
    """(names, rows) of feedback_contributions.csv: time, then each muscle's part from each signal."""
    t, parts = contributions(sol)
    names, rows = ["time_s"], [t]
    for i, m in enumerate(row_names(sol)):
        for j, s in enumerate(part_names(sol)):
            names.append(f"{m}_{s}"), rows.append(parts[i, j])
    return names, np.vstack(rows)


def figure_gains(path: Path, sol) -> None:
    """Heat map of the gains, muscle by signal direction (per signal scale; signed gains on a diverging map)."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    g = gain_matrix(sol)
    names = row_names(sol)
    dirs = sol.ocp.feedback.column_names
    fig, ax = plt.subplots(figsize=(2.0 + 0.55 * len(dirs), 2.0 + 0.2 * len(names)))
    if sol.ocp.feedback.linear:  # signed gains: a diverging map centred on 0
        top = max(float(np.max(np.abs(g))), 1e-12)
        im = ax.imshow(g, aspect="auto", cmap="RdBu_r", vmin=-top, vmax=top)
    else:
        im = ax.imshow(g, aspect="auto", cmap="viridis", vmin=0.0)
    ax.set_xticks(range(len(dirs)), dirs, rotation=60, ha="right", fontsize=7)
    ax.set_yticks(range(len(names)), names, fontsize=6)
    fig.colorbar(im, ax=ax, label="gain (excitation per signal scale)")
    ax.set_title(f"{sol.problem.case}: feedback gains (delay {1e3 * sol.ocp.feedback.tau_s:.0f} ms)", fontsize=9)
    fig.tight_layout()
    fig.savefig(path, dpi=110)
    plt.close(fig)


def figure_contributions(path: Path, sol, muscles: int = 8) -> None:
    """The excitations of the most active muscles, each split into its signals' contributions (stacked)."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    t, parts = contributions(sol)
    names = row_names(sol)
    signals = part_names(sol)
    order = np.argsort(-np.max(np.sum(parts, axis=1), axis=1))[:muscles]
    cols = 2
    rows = int(np.ceil(len(order) / cols))
    fig, axes = plt.subplots(rows, cols, figsize=(11, 2.2 * rows + 0.6), sharex=True, squeeze=False)
    law = sol.ocp.feedback
    for ax, i in zip(axes.flat, order):
        ax.stackplot(t, parts[i], labels=signals, alpha=0.8)
        ax.plot(t, np.sum(parts[i], axis=0), "k-", lw=0.8)
        ax.set_title(f"{names[i]} (standing {law.e_stand[i]:.3f})", fontsize=8)
        ax.grid(alpha=0.3)
    for ax in axes.flat[len(order):]:
        ax.axis("off")
    axes.flat[0].legend(fontsize=7, loc="upper right")
    for ax in axes[-1]:
        ax.set_xlabel("time (s)")
    what = "sensed signal and feedforward" if sol.ocp.layout.n_feedforward else "sensed signal"
    fig.suptitle(f"{sol.problem.case}: excitation above quiet standing by {what}", fontsize=10)
    fig.tight_layout()
    fig.savefig(path, dpi=110)
    plt.close(fig)


def write_feedback_files(folder: Path, sol, figures: bool = True) -> list[str]:
    """All of the above into ``folder`` (the figures only with ``figures``); returns the file names written."""
    write_gains_csv(folder / "gains.csv", sol)
    names, data = contribution_columns(sol)
    with (folder / "feedback_contributions.csv").open("w", newline="") as fh:
        w = csv.writer(fh)
        w.writerow(names)
        w.writerows(np.asarray(data).T.tolist())
    if not figures:
        return ["gains.csv", "feedback_contributions.csv"]
    figure_gains(folder / "gains.png", sol)
    figure_contributions(folder / "feedback_contributions.png", sol)
    return ["gains.csv", "gains.png", "feedback_contributions.csv", "feedback_contributions.png"]
