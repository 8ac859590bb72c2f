"""The README's picture: one finished case's CoM and angles over time, collocation against its stabilised replay.

    python benchmarks/readme_figure.py CASE_DIR [--out docs/images/set1_com.png]

Reads only the case folder's trajectories.csv and summary.json (any finished case, e.g. results/set1_com).
"""
from __future__ import annotations

import argparse
import csv
import json
from pathlib import Path

import matplotlib

matplotlib.use("Agg")
import matplotlib.pyplot as plt
import numpy as np

SIGNALS = (("com_x_cm", "CoM (cm)"), ("trunk_deg", "trunk (deg)"), ("hip_flexion_deg", "hip flexion (deg)"),
           ("knee_flexion_deg", "knee flexion (deg)"), ("ankle_dorsiflexion_deg", "ankle dorsiflexion (deg)"))


def read_columns(path: Path) -> dict[str, np.ndarray]:
    """Every column of a CSV file by name (floats)."""
    with open(path, newline="") as f:
        rows = list(csv.reader(f))
    data = np.array(rows[1:], float)
    return {name: data[:, i] for i, name in enumerate(rows[0])}


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("case_dir")
    ap.add_argument("--out", default="docs/images/set1_com.png")
    args = ap.parse_args()
    folder = Path(args.case_dir)
    cols = read_columns(folder / "trajectories.csv")
    summ = json.loads((folder / "summary.json").read_text())
    fig, axes = plt.subplots(1, len(SIGNALS), figsize=(13, 2.6), sharex=True)
    for ax, (key, label) in zip(axes, SIGNALS):
        ax.plot(cols["time_s"], cols[key], "k-", lw=1.6, label="optimum (collocation)")
        ax.plot(cols["time_s"], cols["forward_" + key], "C1--", lw=1.2, label="stabilised replay")
        ax.set_title(label, fontsize=10)
        ax.set_xlabel("time (s)")
        ax.grid(alpha=0.3)
    axes[0].legend(fontsize=8, loc="upper right")
    mesh = summ["mesh"]
    fig.suptitle(f"{summ['case']}: backward platform translation, the study's spline excitations, "
                 f"{mesh.get('intervals', '')} intervals", fontsize=10)
    fig.tight_layout()
    fig.savefig(args.out, dpi=80)
    print(f"wrote {args.out}")


if __name__ == "__main__":
    main()
