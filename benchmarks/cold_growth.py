"""How the iterations of a solve from the default guess grow when a mesh's intervals are halved, read from the mesh
histories of finished cases (the measure behind the carried start's budget, ``refinement.CARRIED_BUDGET_FACTOR``),
and how many iterations the carried starts took on the same meshes.

    python benchmarks/cold_growth.py [FOLDER ...]   (default: the committed sagittal and 3D reference tables)

Each FOLDER holds a case folder per case with its summary.json. Per folder it prints the ratio of iterations of every
pair of successive meshes both solved from the default guess, one twice the other's intervals (their median, range
and count), the cold iterations per mesh size, the carried starts' iterations per mesh size, and the carried starts
that ran out of their budget.
"""
from __future__ import annotations

import json
import statistics
import sys
from pathlib import Path

from colloc_balance.solver.refinement import own_iterations, solved_from_default_guess as is_cold

ROOT = Path(__file__).resolve().parent.parent
DEFAULT_FOLDERS = [ROOT / "results" / "reference" / "table2_converged",
                   ROOT / "results" / "reference" / "table2_3d_converged"]


def histories(folder: Path) -> dict[str, list[dict]]:
    """Each finished case's mesh history, by case name."""
    out = {}
    for f in sorted(folder.glob("*/summary.json")):
        out[f.parent.name] = json.loads(f.read_text())["mesh"].get("history", [])
    return out


def doubling_ratios(history: list[dict]) -> list[float]:
    """Own iterations of a cold mesh over those of the cold mesh before it, where it has twice the intervals."""
    return [own_iterations(b) / own_iterations(a) for a, b in zip(history, history[1:])
            if is_cold(a) and is_cold(b) and b["intervals"] == 2 * a["intervals"] and own_iterations(a) > 0]


def by_size(cases: dict[str, list[dict]], cold: bool) -> dict[int, list[int]]:
    """Own iterations per mesh size (intervals) of the refined meshes solved from the default guess (``cold``) or
    from the previous optimum."""
    sizes: dict[int, list[int]] = {}
    for history in cases.values():
        for rec in history[1:]:
            if is_cold(rec) == cold and (cold or rec.get("start") == "previous mesh"):
                sizes.setdefault(int(rec["intervals"]), []).append(own_iterations(rec))
    return dict(sorted(sizes.items()))


def report(folder: Path) -> str:
    cases = histories(folder)
    ratios = sorted(r for h in cases.values() for r in doubling_ratios(h))
    lines = [f"{folder} ({len(cases)} cases)"]
    if ratios:
        lines.append(f"  cold iterations per halving: median {statistics.median(ratios):.2f}, "
                     f"range {ratios[0]:.2f}-{ratios[-1]:.2f}, {len(ratios)} pairs")
    for name, cold in (("cold", True), ("carried", False)):
        for n, its in by_size(cases, cold).items():
            lines.append(f"  {name} {n:4d} intervals: {len(its):2d} meshes, iterations {min(its)}-{max(its)}, "
                         f"median {statistics.median(its):.0f}")
    given_up = [(case, rec["intervals"], rec["failed_start"]["iterations"], rec["failed_start"].get("budget"))
                for case, h in cases.items() for rec in h if isinstance(rec.get("failed_start"), dict)]
    for case, n, its, budget in given_up:
        lines.append(f"  given up: {case} {n} intervals after {its} iterations (budget {budget})")
    return "\n".join(lines)


def main() -> None:
    folders = [Path(a) for a in sys.argv[1:]] or DEFAULT_FOLDERS
    for folder in folders:
        if not folder.is_dir():
            sys.exit(f"error: {folder}: not a folder of case folders")
        print(report(folder))


if __name__ == "__main__":
    main()
