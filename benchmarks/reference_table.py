"""The reference summary of a converged sweep: one row per finished case (final mesh, whether it converged,
objective, peaks, estimated remaining errors, chosen start and the spread across starts, iterations, time,
verdicts), as CSV for other tools and as a Markdown table for notes.

    python benchmarks/reference_table.py SWEEP_DIR [--sweep problems/table2.yaml] [--csv FILE] [--markdown]
                                         [--beside OTHER.csv] [--with-beside NAME]

SWEEP_DIR is the output folder of ``colloc-balance sweep`` (a case folder per case with its summary.json);
with ``--sweep`` the cases are taken in the sweep file's order and the unfinished ones are named, so a
partial sweep gives a partial table that says so. ``--beside`` puts another table of the same cases beside it (the
3D table beside the sagittal one): per case its objective and peaks, this table's peaks minus them
(``minus_beside_<peak>``) and the objectives' relative difference. SWEEP_DIR may also be a CSV this script
wrote: ``python benchmarks/reference_table.py results/reference/table2_3d_converged.csv --with-beside sagittal``
prints the README's 3D table (objective and peaks, each with its 3D-minus-sagittal difference).
"""
from __future__ import annotations

import argparse
import csv
import json
import sys
from pathlib import Path

from colloc_balance.solver.refinement import other_starts, own_iterations
from colloc_balance.transcription.outcomes import PEAK_KEYS as PEAKS

COLUMNS = (["case", "final_intervals", "shortest_interval_ms", "converged", "reason", "objective"]
           + [f"peak_{k}" for k in PEAKS] + ["remaining_error_objective"] + [f"remaining_error_{k}" for k in PEAKS]
           + ["chosen_start", "starts_tried", "objective_spread_rel"] + [f"peak_spread_{k}" for k in PEAKS]
           + ["iterations", "mesh_starts", "wall_time_s", "collocation_accepted", "forward_accepted", "versions"])


def mesh_starts(history: list[dict]) -> str:
    """Where each mesh of a loop started, with its iterations: "50 default guess 71; 100 previous mesh 101"; a start
    given up before the one that solved the mesh in brackets ("200 default guess 130 [previous mesh 107]")."""
    def one(rec: dict) -> str:
        given_up = [rec["given_up_start"]] if rec.get("given_up_start") else []
        extra = ([f"{o['start']} {o['iterations']}" for o in other_starts(rec)]
                 + [f"{g} (iterations lost)" for g in given_up])
        return f"{rec['intervals']} {rec['start']} {own_iterations(rec)}" + (f" [{', '.join(extra)}]" if extra else "")
    return "; ".join(one(rec) for rec in history)


def case_row(summary: dict) -> dict:
    """One row of the table from a case's summary.json."""
    mesh = summary["mesh"]
    conv = mesh.get("convergence", {}) or {}
    rem = conv.get("remaining_error", {}) or {}
    starts = summary.get("starts", {}) or {}
    spread = starts.get("peak_spread", {}) or {}
    acc = summary["acceptance"]
    row = {"case": summary["case"], "final_intervals": mesh["intervals"],
           "shortest_interval_ms": 1e3 * mesh["min_interval_s"], "converged": bool(conv.get("converged", False)),
           "reason": conv.get("reason", ""), "objective": summary["solver"]["objective"],
           "remaining_error_objective": rem.get("objective"), "chosen_start": starts.get("chosen", ""),
           "starts_tried": starts.get("tried", 1), "objective_spread_rel": starts.get("objective_spread_rel"),
           "iterations": summary["solver"]["iterations"], "mesh_starts": mesh_starts(mesh.get("history", [])),
           "wall_time_s": summary["solver"]["wall_time_s"],
           "collocation_accepted": bool(acc["collocation"]["accepted"]),
           "forward_accepted": bool(acc["forward"]["accepted"]),
           "versions": json.dumps(summary.get("versions", {}), sort_keys=True)}
    for k in PEAKS:
        row[f"peak_{k}"] = summary["peaks"][k]
        row[f"remaining_error_{k}"] = rem.get(k)
        row[f"peak_spread_{k}"] = spread.get(k)
    return row


def sweep_rows(folder: Path, sweep_file: Path | None = None) -> tuple[list[dict], list[str]]:
    """(rows of the finished cases, in the sweep file's order or else sweep.csv's, names of the cases without
    a summary)."""
    rows, missing = [], []
    order = []
    if sweep_file is not None:
        from colloc_balance.studies.sweep_file import load_sweep

        order = [c.problem.case for c in load_sweep(sweep_file)]
    elif (folder / "sweep.csv").exists():
        with (folder / "sweep.csv").open() as fh:
            order = [r["case"] for r in csv.DictReader(fh)]
    names = order or sorted(p.name for p in folder.iterdir() if p.is_dir())
    for name in names:
        f = folder / name / "summary.json"
        if f.exists():
            rows.append(case_row(json.loads(f.read_text())))
        else:
            missing.append(name)
    return rows, missing


def beside(rows: list[dict], other_csv: Path) -> tuple[list[dict], list[str]]:
    """``rows`` with another table's objective and peaks of the same cases beside them (``beside_objective``,
    ``beside_peak_<k>``) and the differences (``minus_beside_objective_rel``: this objective over the other's minus
    1; ``minus_beside_<k>``: this table's peak minus the other's; empty where the other has no such case), and the
    added column names."""
    with other_csv.open() as fh:
        other = {r["case"]: r for r in csv.DictReader(fh)}
    added = (["beside_objective"] + [f"beside_peak_{k}" for k in PEAKS] + ["minus_beside_objective_rel"]
             + [f"minus_beside_{k}" for k in PEAKS])
    out = []
    for r in rows:
        o = other.get(r["case"]) or {}
        r = dict(r)
        theirs = _number(o.get("objective"))
        r["beside_objective"] = theirs
        r["minus_beside_objective_rel"] = None if theirs is None else r["objective"] / theirs - 1.0
        for k in PEAKS:
            theirs = _number(o.get(f"peak_{k}"))
            mine = r.get(f"peak_{k}")
            r[f"beside_peak_{k}"] = theirs
            r[f"minus_beside_{k}"] = None if theirs is None or mine is None else mine - theirs
        out.append(r)
    return out, added


def _number(cell: str | None) -> float | None:
    return float(cell) if cell not in (None, "") else None


def csv_rows(path: Path) -> list[dict]:
    """The rows of a table this script wrote, its numbers and flags read back as such."""
    def typed(key: str, cell: str):
        if cell in ("True", "False"):
            return cell == "True"
        if key in ("case", "reason", "chosen_start", "mesh_starts", "versions"):
            return cell
        return _number(cell)
    with path.open() as fh:
        return [{k: typed(k, v) for k, v in r.items()} for r in csv.DictReader(fh)]


def beside_markdown(rows: list[dict]) -> str:
    """This table's peaks minus the other's, one row per case."""
    head = "| case | " + " | ".join(PEAKS) + " |\n" + "|---" * (len(PEAKS) + 1) + "|\n"
    return head + "\n".join(f"| {r['case']} | " + " | ".join(_fmt(r[f"minus_beside_{k}"], "+.2f") for k in PEAKS)
                             + " |" for r in rows) + "\n"


def with_beside_markdown(rows: list[dict], other: str) -> str:
    """The final mesh, objective and peaks of each case, each cell "this table's (this minus ``other``'s)": the
    objective's difference in %, the peaks' in cm and deg."""
    units = {k: ("cm" if k.endswith("_cm") else "deg") for k in PEAKS}
    names = [k.removesuffix("_cm").removesuffix("_deg").replace("_", " ").replace("com", "CoM") for k in PEAKS]
    head = ("| case | final mesh | objective (% minus " + other + ") | "
            + " | ".join(f"{n}, {units[k]}" for n, k in zip(names, PEAKS)) + " |\n" + "|---" * (len(PEAKS) + 3) + "|\n")

    def cell(v, d, spec: str, dspec: str, suffix: str = "") -> str:
        return _fmt(v, spec) + ("" if d is None else f" ({format(d, dspec)}{suffix})")

    lines = []
    for r in rows:
        rel = r.get("minus_beside_objective_rel")
        lines.append(f"| {r['case']} | {int(r['final_intervals'])} | "
                     + cell(r["objective"], None if rel is None else 100 * rel, ",.1f", "+.2f", " %") + " | "
                     + " | ".join(cell(r[f"peak_{k}"], r.get(f"minus_beside_{k}"),
                                       ".3f" if units[k] == "cm" else ".2f", "+.3f" if units[k] == "cm" else "+.2f")
                                  for k in PEAKS) + " |")
    return head + "\n".join(lines) + "\n"


def _fmt(v, spec: str) -> str:
    return "-" if v is None else format(v, spec)


def markdown(rows: list[dict]) -> str:
    head = ("| case | intervals | converged | objective | CoM cm | trunk | hip | knee | ankle + | ankle - | remaining "
            "error: objective; largest peak | chosen start | spread: objective %; largest peak | iterations | s | "
            "verdicts |\n" + "|---" * 16 + "|\n")
    lines = []
    for r in rows:
        rem = [(k, r[f"remaining_error_{k}"]) for k in PEAKS if r[f"remaining_error_{k}"] is not None]
        worst = max(rem, key=lambda kv: kv[1], default=(None, None))
        spr = [(k, r[f"peak_spread_{k}"]) for k in PEAKS if r[f"peak_spread_{k}"] is not None]
        widest = max(spr, key=lambda kv: kv[1], default=(None, None))
        verdicts = ("ok" if r["collocation_accepted"] else "REJECTED") + " / " + \
            ("ok" if r["forward_accepted"] else "REJECTED")
        lines.append(
            f"| {r['case']} | {r['final_intervals']} | {'yes' if r['converged'] else 'no'} | {r['objective']:,.1f} | "
            + " | ".join(_fmt(r[f"peak_{k}"], ".3f" if k == "com_cm" else ".2f") for k in PEAKS)
            + f" | {_fmt(r['remaining_error_objective'], '.1f')}; "
            + (f"{worst[1]:.3f} ({worst[0]})" if worst[0] else "-")
            + f" | {r['chosen_start']} | {_fmt(None if r['objective_spread_rel'] is None else 100 * r['objective_spread_rel'], '.2f')}; "
            + (f"{widest[1]:.2f} ({widest[0]})" if widest[0] else "-")
            + f" | {r['iterations']} | {r['wall_time_s']:,.0f} | {verdicts} |")
    return head + "\n".join(lines) + "\n"


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("sweep_dir", type=Path, help="a sweep output folder, or a table this script wrote (CSV)")
    ap.add_argument("--sweep", type=Path, default=None, help="the sweep file (names the unfinished cases)")
    ap.add_argument("--csv", type=Path, default=None, help="write the table here (CSV)")
    ap.add_argument("--markdown", action="store_true", help="print the Markdown table")
    ap.add_argument("--beside", type=Path, default=None,
                    help="another reference CSV of the same cases: its peaks and the differences beside each row")
    ap.add_argument("--with-beside", metavar="NAME", default=None,
                    help="print only the short Markdown table of each case's objective and peaks with their "
                         "differences from the table beside, which it calls NAME (the README's 3D table)")
    a = ap.parse_args()
    if a.sweep_dir.suffix == ".csv" and a.sweep_dir.is_file():
        rows, missing = csv_rows(a.sweep_dir), []
    elif a.sweep_dir.is_dir():
        rows, missing = sweep_rows(a.sweep_dir, a.sweep)
    else:
        sys.exit(f"error: {a.sweep_dir}: neither a sweep output folder nor a table (CSV) this script wrote")
    columns = list(COLUMNS)
    if a.beside:
        rows, added = beside(rows, a.beside)
        columns += added
    if a.with_beside:
        if not rows or "minus_beside_objective_rel" not in rows[0]:
            sys.exit(f"error: {a.sweep_dir}: no table beside it; add --beside OTHER.csv")
        print(with_beside_markdown(rows, a.with_beside), end="")
        return
    if a.csv:
        a.csv.parent.mkdir(parents=True, exist_ok=True)
        with a.csv.open("w", newline="") as fh:
            w = csv.DictWriter(fh, fieldnames=columns)
            w.writeheader()
            w.writerows(rows)
    if a.markdown or not a.csv:
        print(markdown(rows), end="")
        if a.beside:
            print(beside_markdown(rows), end="")
    print(f"{len(rows)} cases finished" + (f"; not finished: {', '.join(missing)}" if missing else ""))


if __name__ == "__main__":
    main()
