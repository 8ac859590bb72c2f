"""``colloc-balance report DIR``: the study's figures and a Markdown table from a sweep's folders.

Reads ``DIR/<case>/summary.json`` and ``trajectories.csv`` only, so it works on any finished or
partly finished sweep. Writes ``DIR/report/`` with PNG and PDF figures, ``cases.md`` and ``index.html``.
"""
from __future__ import annotations

import csv
import json
from pathlib import Path

import numpy as np

from colloc_balance.output.html import accepted_by_both, write_study_page

PEAKS = [("com_cm", "CoM (cm)"), ("trunk_deg", "trunk (deg)"), ("hip_flexion_deg", "hip (deg)"),
         ("knee_flexion_deg", "knee (deg)"), ("ankle_dorsiflexion_deg", "ankle dorsiflexion (deg)")]
EFFORT_LEVELS = [("set3_low", "low k_mu = 0.0005"), ("set2", "medium k_mu = 0.005"), ("set3_high", "high k_mu = 0.05")]


#: Folder-name suffix of a study case solved under another control mode (problems/feedback/: set1_com_feedback).
VARIANT_SUFFIXES = ("_feedback",)


def study_case(name: str) -> str:
    """The study's case a folder name stands for (set2_cond4_feedback -> set2_cond4)."""
    for suffix in VARIANT_SUFFIXES:
        if name.endswith(suffix):
            return name[:-len(suffix)]
    return name


def load_summaries(folder: Path, by_study_case: bool = False) -> dict[str, dict]:
    """summary.json of every case folder, keyed by folder name (or by the study case it stands for); each
    summary carries its folder name as ``_folder``."""
    out = {}
    for f in sorted(folder.glob("*/summary.json")):
        try:
            s = json.loads(f.read_text())
        except json.JSONDecodeError:
            continue
        s["_folder"] = f.parent.name
        out[study_case(f.parent.name) if by_study_case else f.parent.name] = s
    return out


def _trajectory(folder: Path, case: str) -> dict[str, np.ndarray] | None:
    f = folder / case / "trajectories.csv"
    if not f.is_file():
        return None
    with f.open() as fh:
        rows = list(csv.reader(fh))
    data = np.array(rows[1:], float)
    return {name: data[:, i] for i, name in enumerate(rows[0])}


def _series(summaries: dict, prefix: str) -> list[dict]:
    """Cases named ``<prefix>_condN`` sorted by k_theta / k_x."""
    rows = [s for name, s in summaries.items() if name.startswith(prefix + "_cond")]
    return sorted(rows, key=lambda s: s["weights"]["k_theta"] / max(s["weights"]["k_x"], 1e-12))


def _ratio(s: dict) -> float:
    return s["weights"]["k_theta"] / max(s["weights"]["k_x"], 1e-12)


def figure_set1(folder: Path, out: Path, plt) -> list[Path]:
    cases = [c for c in ("set1_com", "set1_trunk") if (folder / c).is_dir()]
    if not cases:
        return []
    fig, axes = plt.subplots(5, 1, figsize=(7, 11), sharex=True)
    cols = [("com_x_cm", "CoM (cm)"), ("trunk_deg", "trunk (deg)"), ("hip_flexion_deg", "hip flexion (deg)"),
            ("knee_flexion_deg", "knee flexion (deg)"), ("ankle_dorsiflexion_deg", "ankle dorsiflexion (deg)")]
    for case, style in zip(cases, ("k-", "b--")):
        tr = _trajectory(folder, case)
        if tr is None:
            continue
        for ax, (col, label) in zip(axes, cols):
            ax.plot(tr["time_s"], tr[col], style, label=case)
            ax.set_ylabel(label)
            ax.grid(alpha=0.3)
    axes[0].legend()
    axes[-1].set_xlabel("time (s)")
    fig.suptitle("Set 1: CoM-only and trunk-only costs")
    fig.tight_layout()
    return _save(fig, out / "set1_time_courses", plt)


def figure_set2(summaries: dict, out: Path, plt) -> list[Path]:
    rows = _series(summaries, "set2")
    if not rows:
        return []
    fig, axes = plt.subplots(1, len(PEAKS), figsize=(16, 3.5))
    x = [_ratio(s) for s in rows]
    for ax, (key, label) in zip(axes, PEAKS):
        ax.plot(x, [s["peaks"][key] for s in rows], "ko-")
        ax.set_xlabel("k_theta / k_x")
        ax.set_title(f"peak {label}")
        ax.grid(alpha=0.3)
    fig.suptitle("Set 2: peaks against the trunk/CoM weight ratio (k_mu = 0.005)")
    fig.tight_layout()
    return _save(fig, out / "set2_peaks", plt)


def figure_set3(summaries: dict, out: Path, plt) -> list[Path]:
    series = [(label, _series(summaries, prefix)) for prefix, label in EFFORT_LEVELS]
    if not any(rows for _, rows in series):
        return []
    keys = PEAKS + [("mean_sum_sq_activation", "mean sum a^2")]
    fig, axes = plt.subplots(1, len(keys), figsize=(19, 3.5))
    for (label, rows), style in zip(series, ("g^-", "ko-", "rs-")):
        if not rows:
            continue
        x = [_ratio(s) for s in rows]
        for ax, (key, title) in zip(axes, keys):
            y = [s["effort"][key] if key == "mean_sum_sq_activation" else s["peaks"][key] for s in rows]
            ax.plot(x, y, style, label=label)
            ax.set_xlabel("k_theta / k_x")
            ax.set_title(title)
            ax.grid(alpha=0.3)
    axes[0].legend(fontsize=7)
    fig.suptitle("Set 3: effort priority low / medium / high")
    fig.tight_layout()
    return _save(fig, out / "set3_effort", plt)


def figure_peaks(summaries: dict, path: Path) -> Path:
    """One bar group per case: every peak, cases in the order given (a sweep's overview, ``peaks.png``)."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    names = list(summaries)
    fig, axes = plt.subplots(1, len(PEAKS), figsize=(16, 0.8 + 0.28 * max(len(names), 4)), sharey=True)
    y = np.arange(len(names))
    for ax, (key, label) in zip(axes, PEAKS):
        vals = [summaries[n]["peaks"][key] if summaries[n]["solver"]["success"] else np.nan for n in names]
        ax.barh(y, vals, color=["tab:blue" if accepted_by_both(summaries[n]) else "tab:red" for n in names])
        ax.set_title(label, fontsize=9)
        ax.grid(axis="x", alpha=0.3)
    axes[0].set_yticks(y, names, fontsize=7)
    axes[0].invert_yaxis()
    fig.suptitle("Peaks of every case (red: a verdict rejected it)", fontsize=10)
    fig.tight_layout()
    fig.savefig(path, dpi=100)
    plt.close(fig)
    return path


def _save(fig, stem: Path, plt) -> list[Path]:
    paths = [stem.with_suffix(".png"), stem.with_suffix(".pdf")]
    for p in paths:
        fig.savefig(p, dpi=120)
    plt.close(fig)
    return paths


def markdown_table(summaries: dict) -> str:
    head = ("| case | k_x | k_theta | k_mu | status | iter | wall s | CoM cm | trunk deg | hip deg | knee deg | "
            "ankle +/- deg | mean sum a^2 | collocation | forward | max gap deg | max correction | Fy min/max N |")
    lines = [head, "|" + "---|" * 18]
    for name, s in summaries.items():
        w, p, a = s["weights"], s["peaks"], s["acceptance"]
        gap = a["forward"].get("max_joint_gap_deg")  # null when the simulation diverged at once
        corr = a["forward"].get("max_feedback_correction")
        feet = s.get("feet", {})
        lines.append(
            f"| {name} | {w['k_x']:g} | {w['k_theta']:g} | {w['k_mu']:g} | {s['solver']['status']} | "
            f"{s['solver']['iterations']} | {s['solver']['wall_time_s']:.1f} | {p['com_cm']:.2f} | {p['trunk_deg']:.2f} | "
            f"{p['hip_flexion_deg']:.2f} | {p['knee_flexion_deg']:.2f} | {p['ankle_dorsiflexion_deg']:.2f}/"
            f"{p['ankle_plantarflexion_deg']:.2f} | {s['effort']['mean_sum_sq_activation']:.4f} | "
            f"{'accepted' if a['collocation']['accepted'] else 'REJECTED'} | "
            f"{'accepted' if a['forward']['accepted'] else 'REJECTED'} | "
            f"{'n/a' if gap is None else f'{gap:.2f}'} | {'n/a' if corr is None else f'{corr:.3f}'} | "
            f"{feet.get('fy_min_N', float('nan')):.0f}/{feet.get('fy_max_N', float('nan')):.0f} |")
    return "\n".join(lines) + "\n"


def convergence_table(summaries: dict) -> str:
    """Per case: the mesh convergence (meshes solved, final mesh, verdict, estimated remaining error of the
    objective and the peaks) and how its starts compare (the kept one, the spread over the successful ones)."""
    head = ("| case | meshes (intervals) | shortest ms | converged | objective | remaining: objective % | CoM cm | "
            "trunk deg | hip deg | knee deg | ankle +/- deg | starts ok/tried | kept | objective spread % | "
            "largest peak spread |")
    lines = [head, "|" + "---|" * 15]

    def f(v, fmt):
        return "?" if v is None else format(v, fmt)
    for name, s in summaries.items():
        m, st = s.get("mesh", {}), s.get("starts", {})
        conv = m.get("convergence")
        obj = s["solver"]["objective"]
        if conv is None:
            meshes, verdict, rem = str(m.get("intervals", "?")), "off", {}
        else:
            meshes = " > ".join(str(r["intervals"]) for r in m["history"])
            verdict, rem = ("yes" if conv["converged"] else "NO"), conv["remaining_error"]
        spread = st.get("peak_spread") or {}
        worst = max(spread.items(), key=lambda kv: kv[1] / (0.02 if kv[0] == "com_cm" else 0.1), default=None)
        lines.append(
            f"| {name} | {meshes} | {f(1e3 * m['min_interval_s'] if 'min_interval_s' in m else None, '.2f')} | "
            f"{verdict} | {obj:.6g} | {f(None if rem.get('objective') is None else 100 * rem['objective'] / abs(obj), '.2f')} | "
            f"{f(rem.get('com_cm'), '.3f')} | {f(rem.get('trunk_deg'), '.3f')} | {f(rem.get('hip_flexion_deg'), '.3f')} | "
            f"{f(rem.get('knee_flexion_deg'), '.3f')} | {f(rem.get('ankle_dorsiflexion_deg'), '.3f')}/"
            f"{f(rem.get('ankle_plantarflexion_deg'), '.3f')} | {st.get('succeeded', '?')}/{st.get('tried', '?')} | "
            f"{st.get('chosen', '?')} | {f(None if 'objective_spread_rel' not in st else 100 * st['objective_spread_rel'], '.2f')} | "
            + ("" if worst is None else f"{worst[0]} {worst[1]:.3f}") + " |")
    return "\n".join(lines) + "\n"


def make_report(folder: str | Path, log=print, out: str | Path | None = None) -> list[Path]:
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    folder = Path(folder)
    summaries = load_summaries(folder)
    if not summaries:
        raise FileNotFoundError(f"{folder}: no <case>/summary.json found; run `colloc-balance sweep` first")
    out = Path(out) if out is not None else folder / "report"
    out.mkdir(parents=True, exist_ok=True)
    paths = figure_set1(folder, out, plt) + figure_set2(summaries, out, plt) + figure_set3(summaries, out, plt)
    table = out / "cases.md"
    table.write_text(f"# Cases in {folder}\n\n" + markdown_table(summaries)
                     + "\n## Mesh convergence and starts\n\n" + convergence_table(summaries))
    paths.append(table)
    paths.append(write_study_page(out, f"Report of {folder.name}", cases={n: folder / n for n in summaries},
                                  figures=[p for p in paths if p.suffix == ".png"]))
    for p in paths:
        log(f"wrote {p}")
    return paths


VARIANT_STYLES = ("ko-", "bs--", "r^-.", "gv:", "md-", "c<--", "y>-.")


def variant_label(folder: Path, summaries: dict) -> str:
    """A variant's label: its folder name and, when its cases share them, the overrides they ran under."""
    overrides = {json.dumps(s.get("overrides", {}), sort_keys=True) for s in summaries.values()}
    if len(overrides) == 1:
        o = json.loads(overrides.pop())
        if o:
            return f"{folder.name} (" + ", ".join(f"{k}={v}" for k, v in o.items()) + ")"
    return folder.name


def figure_variants(variants: list[tuple[str, dict]], out: Path, plt) -> list[Path]:
    """Set 2 and Set 3 peaks against k_theta / k_x, one line per variant (Set 3: one row per effort level)."""
    levels = [(prefix, label) for prefix, label in EFFORT_LEVELS
              if any(_series(s, prefix) for _, s in variants)]
    if not levels:
        return []
    fig, axes = plt.subplots(len(levels), len(PEAKS), figsize=(17, 3.3 * len(levels)), squeeze=False)
    for r, (prefix, level) in enumerate(levels):
        for (label, summaries), style in zip(variants, VARIANT_STYLES * 4):
            rows = _series(summaries, prefix)
            if not rows:
                continue
            x = [_ratio(s) for s in rows]
            for ax, (key, title) in zip(axes[r], PEAKS):
                ax.plot(x, [s["peaks"][key] for s in rows], style, label=label, ms=4)
                ax.set_title(f"{level}: {title}", fontsize=8)
                ax.set_xlabel("k_theta / k_x")
                ax.grid(alpha=0.3)
    axes[0, 0].legend(fontsize=7)
    fig.suptitle("Variants side by side (Set 2 = medium effort priority; Set 3 = low and high)")
    fig.tight_layout()
    return _save(fig, out / "variants_peaks", plt)


def variants_table(variants: list[tuple[str, dict]]) -> str:
    """Peaks of every case, one row per case and variant."""
    head = ("| case | variant | status | objective | CoM cm | trunk deg | hip deg | knee deg | ankle +/- deg | "
            "collocation | forward |")
    lines = [head, "|" + "---|" * 11]
    cases = []
    for _, summaries in variants:
        cases += [c for c in summaries if c not in cases]
    for case in cases:
        for label, summaries in variants:
            s = summaries.get(case)
            if s is None:
                lines.append(f"| {case} | {label} | not run | | | | | | | | |")
                continue
            p, a = s["peaks"], s["acceptance"]
            lines.append(
                f"| {case} | {label} | {s['solver']['status']} | {s['solver']['objective']:.1f} | {p['com_cm']:.2f} | "
                f"{p['trunk_deg']:.2f} | {p['hip_flexion_deg']:.2f} | {p['knee_flexion_deg']:.2f} | "
                f"{p['ankle_dorsiflexion_deg']:.2f}/{p['ankle_plantarflexion_deg']:.2f} | "
                f"{'accepted' if a['collocation']['accepted'] else 'REJECTED'} | "
                f"{'accepted' if a['forward']['accepted'] else 'REJECTED'} |")
    return "\n".join(lines) + "\n"


def make_variants_report(folders: list[str | Path], out: str | Path, log=print) -> list[Path]:
    """Several sweeps of the same cases (variants: overrides, models) side by side in ``out``."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    variants = []
    for f in map(Path, folders):
        summaries = load_summaries(f, by_study_case=True)  # open-loop and feedback folders side by side
        if not summaries:
            raise FileNotFoundError(f"{f}: no <case>/summary.json found; run `colloc-balance sweep` into it first")
        variants.append((variant_label(f, summaries), summaries))
    out = Path(out)
    out.mkdir(parents=True, exist_ok=True)
    paths = figure_variants(variants, out, plt)
    table = out / "variants.md"
    table.write_text("# Variants\n\n" + "\n".join(f"- {label}: {f}" for (label, _), f in zip(variants, folders))
                     + "\n\n" + variants_table(variants))
    paths.append(table)
    paths.append(write_study_page(out, "Variants side by side", cases={
        f"{Path(f).name}/{s['_folder']}": Path(f) / s["_folder"] for f, (_, summaries) in zip(folders, variants)
        for s in summaries.values()},
        figures=[p for p in paths if p.suffix == ".png"]))
    for p in paths:
        log(f"wrote {p}")
    return paths
