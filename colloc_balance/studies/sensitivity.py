"""``colloc-balance sensitivity``: one constant of a problem walked through values, each point solved,
verified and written as a normal case folder.

The parameter is any numeric key of the problem file by its dotted path (``effort_scale``,
``weights.k_theta``, ``delay.duration_s``, ``bounds.activation.1`` for the upper activation bound,
``terminal_weights.k_vf``) or a model constant through ``model_overrides.<key>`` (see
``model.overrides``). The default value (the problem's own) is solved first, from the default
guess; the walk then goes up and down from it, each point warm-started from its neighbour (a
failed warm start is retried from the default guess). Cost weights and the effort scale are
parameters of the NLP, so one built NLP serves the whole walk; any other key rebuilds it per point.

Writes ``OUT/<case>_<param>_<value>/`` per point, ``OUT/sensitivity.csv`` (one row per point:
peaks, cost terms, effort ratio, verdicts and, for NLP parameters, the exact local derivatives of
``local_sensitivity``) and ``OUT/sensitivity.png``. Finished points of the same configuration are
not solved again (their optimum still warm-starts the next point).
"""
from __future__ import annotations

import csv
import json
import math
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np

from colloc_balance.output.html import write_study_page
from colloc_balance.output.folders import check_output_folder, remove_partial_folders
from colloc_balance.problem.problem_file import load_problem, read_raw
from colloc_balance.problem.problem import Problem
from colloc_balance.problem.dotted import get_dotted
from colloc_balance.transcription.outcomes import PEAK_KEYS

#: Dotted keys that are parameters of the NLP (no rebuild between points).
NLP_PARAMETERS = {"effort_scale"} | {f"weights.{k}" for k in ("k_x", "k_theta", "k_mu")} | {
    f"terminal_weights.{k}" for k in ("k_xf", "k_vf", "k_af", "k_thetaf", "k_omegaf")}
#: Model override keys that scale a constant (default 1 when the problem does not set them).
_SCALE_OVERRIDES = ("strength_scale", "body_mass_scale")
PEAK_COLUMNS = PEAK_KEYS


def parse_values(values: str | None, range_: str | None) -> list[float]:
    """``--values 1,2,3`` or ``--range LO:HI:N[:log]`` -> the list of values."""
    if (values is None) == (range_ is None):
        raise ValueError("give exactly one of --values V1,V2,... and --range LO:HI:N[:log]")
    if values is not None:
        try:
            out = [float(v) for v in values.split(",") if v.strip()]
        except ValueError as exc:
            raise ValueError(f"--values {values!r}: expected comma-separated numbers, e.g. 1000,3000,10000") from exc
        if not out:
            raise ValueError(f"--values {values!r}: expected at least one number")
        return out
    parts = range_.split(":")
    try:
        lo, hi, n = float(parts[0]), float(parts[1]), int(parts[2])
        spacing = parts[3] if len(parts) > 3 else "lin"
    except (IndexError, ValueError) as exc:
        raise ValueError(f"--range {range_!r}: expected LO:HI:N or LO:HI:N:log, e.g. 1000:300000:8:log") from exc
    if n < 2 or spacing not in ("lin", "log") or len(parts) > 4:
        raise ValueError(f"--range {range_!r}: expected N >= 2 and the spacing 'log' or nothing")
    if spacing == "log":
        if lo <= 0 or hi <= 0:
            raise ValueError(f"--range {range_!r}: a log range needs LO > 0 and HI > 0")
        return [float(v) for v in np.geomspace(lo, hi, n)]
    return [float(v) for v in np.linspace(lo, hi, n)]


def default_value(problem: Problem, doc: dict, param: str) -> float:
    """The value ``param`` has in ``problem`` (its file, or the default the file leaves implicit)."""
    from colloc_balance.model.overrides import KEYS
    from colloc_balance.model.schema import load_model

    node = get_dotted(doc, param)
    if isinstance(node, (int, float)) and not isinstance(node, bool):
        return float(node)
    head, _, key = param.partition(".")
    known = {"effort_scale": problem.effort_scale, "delay.duration_s": problem.delay.duration_s,
             "bounds.activation.0": problem.bounds.activation[0], "bounds.activation.1": problem.bounds.activation[1],
             **{f"weights.{k}": v for k, v in problem.weights.items()},
             **{f"terminal_weights.{k}": v for k, v in problem.terminal_weights.items()}}
    if param in known:
        return float(known[param])
    if head == "model_overrides" and key.split(".")[0] in KEYS:
        if key in _SCALE_OVERRIDES or key.startswith("strength_scale_of."):
            return 1.0
        model = load_model(problem.model_file)
        if key == "cop_toe_limit_m":
            return model.feet[0].toe_x_m if model.is_3d else model.contact.toe_x_m
        return float(getattr(model.muscle_model, key))
    raise ValueError(f"--param {param!r}: not a numeric key of {problem.file} (nor one with a known default); "
                     "give a dotted key such as effort_scale, weights.k_theta, delay.duration_s, "
                     "bounds.activation.1 or model_overrides.strength_scale")


@dataclass
class Point:
    value: float
    problem: Problem
    is_default: bool


def plan(problem_file: str | Path, param: str, values: list[float], overrides: dict | None = None,
         tag: str | None = None) -> list[Point]:
    """The points of the walk in solve order: the default value first, then up, then down. Each point's case is
    ``<case>_<tag>_<value>`` (``tag``: the key without ``model_overrides.``, dots as dashes, unless given)."""
    overrides = dict(overrides or {})
    base = load_problem(problem_file, overrides)
    doc = read_raw(Path(problem_file))
    default = default_value(base, doc, param)
    vals = sorted(set(values) | {default})
    i0 = vals.index(default)
    order = [vals[i0]] + vals[i0 + 1:] + vals[:i0][::-1]
    tag = tag or param.replace("model_overrides.", "").replace(".", "-")
    points = [Point(v, load_problem(problem_file, {**overrides, param: v, "case": f"{base.case}_{tag}_{v:.6g}"}),
                    v == default) for v in order]
    if len({pt.problem.symmetry for pt in points}) > 1:  # a walk across the symmetric half's limits: one NLP for all
        points = [Point(pt.value, load_problem(problem_file, {**overrides, param: pt.value, "symmetry": "none",
                                                              "case": pt.problem.case}), pt.is_default)
                  for pt in points]
    return points


def run_sensitivity(problem_file: str | Path, param: str, values: list[float], out: str | Path,
                    overrides: dict | None = None, intervals: int | None = None, local: bool = True,
                    log=print, print_level: int = 0, tag: str | None = None) -> list[dict]:
    """Solve, verify and write every point (see the module docstring); returns the table rows. ``print_level``:
    Ipopt's, for every solve; ``tag``: the points' case names (``plan``)."""
    from colloc_balance.output.terminal import format_summary
    from colloc_balance.studies.starts import load_guess
    from colloc_balance.studies.sweep import is_done

    points = plan(problem_file, param, values, overrides, tag)
    if intervals:
        points = [Point(pt.value, pt.problem.with_intervals(intervals), pt.is_default) for pt in points]
    out = check_output_folder(out, n_cases=len(points), n_points=points[0].problem.n_points)
    remove_partial_folders(out)
    nlps = _NLPs(param in NLP_PARAMETERS, print_level)
    rows: list[dict] = []
    by_value: dict[float, object] = {}
    own_mesh = None  # the converged mesh nodes of the problem's own value (point 0)
    for k in range(len(points)):
        if k == 1 and points[0].problem.mesh.convergence.enabled and own_mesh is not None:
            # the walk runs on the converged mesh of the problem's own value: one mesh for every point, so
            # the curves and the finite differences do not mix mesh changes into the parameter's effect
            points = points[:1] + [Point(q.value, q.problem.on_fixed_mesh(own_mesh), q.is_default) for q in points[1:]]
            log(f"the other points are solved on its converged mesh ({len(own_mesh) - 1} intervals)")
        pt, neighbour = points[k], _neighbour(points, k)
        folder = out / pt.problem.case
        if is_done(out, pt.problem):
            summ = json.loads((folder / "summary.json").read_text())
            by_value[pt.value], nodes = load_guess(folder)
            if k == 0 and nodes is not None:
                own_mesh = nodes
            log(f"[{k + 1}/{len(points)}] {param} = {pt.value:.6g}: finished before, kept")
        else:
            log(f"[{k + 1}/{len(points)}] {param} = {pt.value:.6g}" + (" (the problem's own value)" if pt.is_default
                else f", warm from {neighbour:.6g}") + ": solving ...")
            sol, summ = _solve_point(out, pt, k, by_value.get(neighbour) if k > 0 else None, param, neighbour, nlps,
                                     local, log)
            if k == 0 and pt.problem.mesh.convergence.enabled:
                own_mesh = sol.ocp.nodes
            if sol.success:
                by_value[pt.value] = sol
            log(format_summary(summ))
        rows.append(table_row(param, pt, summ))
    return _write_walk_outputs(rows, problem_file, overrides, param, out, log)


def _neighbour(points: list[Point], k: int) -> float:
    """The value point ``k`` starts from: the previous point of the same direction from the default, or the
    default."""
    default = points[0].value
    prev = points[k - 1].value if k > 0 else default
    same_side = k > 0 and (points[k].value > default) == (prev > default) and prev != default
    return prev if same_side else default


@dataclass
class _NLPs:
    """The built NLPs of a walk and their solvers (cold and warm): one for every point when the walked key is a
    parameter of the NLP (``shared``), else one per point."""

    shared: bool
    print_level: int
    cache: dict = field(default_factory=dict)

    def solvers(self, problem: Problem) -> tuple:
        """(ocp, cold solver factory, warm solver factory) for ``problem``."""
        from colloc_balance.solver.ipopt import Solver
        from colloc_balance.transcription.ocp import build_ocp

        if not (self.shared and "ocp" in self.cache):
            self.cache = {"ocp": build_ocp(problem)}
        own = self.cache

        def solver(warm: bool):
            if warm not in own:
                own[warm] = Solver(own["ocp"], warm=warm, print_level=self.print_level)
            return own[warm]

        return own["ocp"], lambda: solver(False), lambda: solver(True)

    def forget(self) -> None:
        self.cache = {}


def _solve_point(out: Path, pt: Point, k: int, guess, param: str, neighbour: float, nlps: _NLPs, local: bool,
                 log) -> tuple:
    """Solve one point (the first with its mesh converged when the problem says so; the others warm from
    ``guess``, the neighbour's optimum), write its folder and, for an NLP parameter, its local derivatives;
    (solution, summary)."""
    from colloc_balance.output.summary import summary_json
    from colloc_balance.studies.case import attempt_record, solve_with_fallback, write_checked_case

    if k == 0 and pt.problem.mesh.convergence.enabled:
        from colloc_balance.solver.refinement import solve_converged

        sol = solve_converged(pt.problem, print_level=nlps.print_level, log=lambda line: log("    " + line))
        attempts = [attempt_record("default guess", sol)]
        nlps.forget()
    else:
        ocp, cold, warm = nlps.solvers(pt.problem)
        if guess is not None and np.shape(guess.w) != ocp.w0.shape:
            guess = None
        sol, attempts = solve_with_fallback(pt.problem, cold, warm, guess, f"warm from {param} = {neighbour:.6g}")
    summ = write_checked_case(out, pt.problem, sol, attempts)
    if local and param in NLP_PARAMETERS and sol.success:
        from colloc_balance.solver.local_sensitivity import parametric_sensitivity

        summ["local_sensitivity"] = parametric_sensitivity(sol, param)
        folder = out / pt.problem.case
        tmp = folder / "summary.json.tmp"
        tmp.write_text(summary_json(summ))
        tmp.replace(folder / "summary.json")
    return sol, summ


def _write_walk_outputs(rows: list[dict], problem_file, overrides, param: str, out: Path, log) -> list[dict]:
    """sensitivity.csv, sensitivity.png and the walk's page; the rows in the order of the values."""
    rows.sort(key=lambda r: r["value"])
    csv_path = write_table(out / "sensitivity.csv", rows)
    base_case = load_problem(problem_file, overrides).case
    png = plot_sensitivity(rows, param, out / "sensitivity.png", base_case, log_x=_log_spaced([r["value"] for r in rows]))
    page = write_study_page(out, f"Sensitivity of {base_case} to {param}", figures=[png])
    log(f"wrote {csv_path}, {png} and {page}")
    return rows


def _log_spaced(values: list[float]) -> bool:
    """Plot on a log axis: positive values spanning more than a factor of 20."""
    v = np.array(values, float)
    return bool(len(v) > 1 and np.all(v > 0) and v.max() / v.min() > 20)


def table_row(param: str, pt: Point, summ: dict) -> dict:
    """One row of sensitivity.csv from a case summary."""
    t = summ["solver"]["terms"]
    acc = summ["acceptance"]
    row = {"param": param, "value": pt.value, "is_default": pt.is_default, "case": pt.problem.case,
           "status": summ["solver"]["status"], "success": summ["solver"]["success"],
           "iterations": sum(a["iterations"] for a in summ.get("attempts", [])) or summ["solver"]["iterations"],
           "objective": summ["solver"]["objective"]}
    row.update({f"peak_{k}": summ["peaks"][k] for k in PEAK_COLUMNS})
    row.update({f"term_{k}": v for k, v in t.items()})
    row["effort_ratio"] = t["effort"] / max(t["com"] + t["trunk"], 1e-300)
    row["collocation_accepted"] = acc["collocation"]["accepted"]
    row["forward_accepted"] = acc["forward"]["accepted"]
    row["max_joint_gap_deg"] = acc["forward"].get("max_joint_gap_deg", math.nan)
    row["max_feedback_correction"] = acc["forward"].get("max_feedback_correction", math.nan)
    ls = summ.get("local_sensitivity")
    if ls:
        row["d_objective"] = ls["objective"]
        for k in PEAK_COLUMNS:
            row[f"d_peak_{k}"] = ls["peaks"][k]["derivative"]
            row[f"d_peak_{k}_note"] = ls["peaks"][k]["note"]
        row["active_set_note"] = ls["active_set"]["note"]
    return row


def write_table(path: Path, rows: list[dict]) -> Path:
    names: list[str] = []
    for r in rows:
        names += [k for k in r if k not in names]
    with path.open("w", newline="") as fh:
        w = csv.DictWriter(fh, fieldnames=names)
        w.writeheader()
        w.writerows(rows)
    return path


def plot_sensitivity(rows: list[dict], param: str, path: Path, title: str = "", log_x: bool = False) -> Path:
    """Peaks, cost terms, effort ratio and verdicts against the parameter (2 x 2 panels)."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    x = np.array([r["value"] for r in rows])
    fig, axes = plt.subplots(2, 2, figsize=(11, 8), sharex=True)
    ax = axes[0, 0]
    for k, label in (("trunk_deg", "trunk"), ("hip_flexion_deg", "hip"), ("knee_flexion_deg", "knee"),
                     ("ankle_dorsiflexion_deg", "ankle dorsi"), ("ankle_plantarflexion_deg", "ankle plantar")):
        ax.plot(x, [r[f"peak_{k}"] for r in rows], "o-", label=label)
    ax.set_ylabel("peak angle (deg)")
    ax.legend(fontsize=8)
    ax2 = ax.twinx()
    ax2.plot(x, [r["peak_com_cm"] for r in rows], "ks--", label="CoM")
    ax2.set_ylabel("peak CoM (cm), dashed")
    ax = axes[0, 1]
    for k in ("com", "trunk", "effort"):
        y = np.array([r[f"term_{k}"] for r in rows], float)
        if np.any(y > 0):  # a term whose weight is zero (set1_com's trunk) has no place on a log axis
            ax.plot(x[y > 0], y[y > 0], "o-", label=k)
    ax.plot(x, [r["objective"] for r in rows], "k.-", label="objective")
    ax.set_yscale("log")
    ax.set_ylabel("cost term (cost units)")
    ax.legend(fontsize=8)
    ax = axes[1, 0]
    ax.plot(x, [r["effort_ratio"] for r in rows], "o-")
    ax.set_ylabel("effort / (CoM + trunk)")
    ax = axes[1, 1]
    for k, label, mk in (("collocation_accepted", "collocation end state", "o"),
                         ("forward_accepted", "stabilised replay", "s")):
        ok = np.array([bool(r[k]) for r in rows])
        y = np.full(len(rows), 1.0 if mk == "o" else 0.0)
        ax.scatter(x[ok], y[ok], marker=mk, color="tab:green", label=f"{label}: accepted")
        ax.scatter(x[~ok], y[~ok], marker="x", color="tab:red", label=f"{label}: rejected")
    solved = np.array([bool(r["success"]) for r in rows])
    ax.scatter(x[~solved], np.full((~solved).sum(), 0.5), marker="x", color="k", label="not solved")
    ax.set_yticks([0, 0.5, 1])
    ax.set_yticklabels(["forward", "solver", "collocation"])
    ax.set_ylim(-0.5, 1.5)
    ax.legend(fontsize=7, loc="center right")
    for a in axes.ravel():
        if log_x:
            a.set_xscale("log")
        a.grid(alpha=0.3)
    default = [r["value"] for r in rows if r["is_default"]]
    for a in axes.ravel():
        for d in default:
            a.axvline(d, color="0.6", ls=":")
    axes[1, 0].set_xlabel(param)
    axes[1, 1].set_xlabel(param)
    fig.suptitle(f"{title}: sensitivity to {param} "
                 "(dotted line: the problem's own value)")
    fig.tight_layout()
    fig.savefig(path, dpi=110)
    plt.close(fig)
    return path
