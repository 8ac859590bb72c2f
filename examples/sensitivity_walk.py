"""A sensitivity walk: one constant of the problem through a few values, each point solved, verified and
written, with a table (sensitivity.csv) and a plot.

    python examples/sensitivity_walk.py [--intervals 12] [--out examples_out/sensitivity]

Here the effort scale s_mu of set2_cond4 (how dear effort is against excursion), at half and at its calibrated
value: the table shows how the objective and every peak move with it.
"""
from __future__ import annotations

import argparse
from pathlib import Path

from colloc_balance.studies.sensitivity import run_sensitivity

PROBLEMS = Path(__file__).resolve().parent.parent / "problems"


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--intervals", type=int, default=12, help="mesh intervals (default 12)")
    ap.add_argument("--out", default="examples_out/sensitivity", help="output folder")
    args = ap.parse_args()

    rows = run_sensitivity(PROBLEMS / "set2_cond4.yaml", "effort_scale", [1350.0, 2700.0], args.out,
                           overrides={"mesh.convergence.enabled": False}, intervals=args.intervals, local=False)
    for r in rows:
        print(f"effort_scale {r['value']:7.0f}: objective {r['objective']:10.1f}, trunk {r['peak_trunk_deg']:6.2f} deg, "
              f"hip {r['peak_hip_flexion_deg']:6.2f} deg, CoM {r['peak_com_cm']:5.2f} cm, "
              f"stabilised replay accepted: {r['forward_accepted']}")


if __name__ == "__main__":
    main()
