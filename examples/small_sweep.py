"""A small sweep and its report: the study's two Set 1 cases and one Set 2 case warm-started from the first.

    python examples/small_sweep.py [--intervals 12] [--out examples_out/sweep]

A sweep file lists problem files and which finished case warm-starts which; every case is solved, verified and
written to its own folder, and a rerun of the same command skips the finished ones. ``make_report`` then draws
the study's figures and writes a table of the peaks.
"""
from __future__ import annotations

import argparse
from pathlib import Path

import colloc_balance as cb

PROBLEMS = Path(__file__).resolve().parent.parent / "problems"


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--intervals", type=int, default=12, help="mesh intervals of every case (default 12)")
    ap.add_argument("--out", default="examples_out/sweep", help="output folder (default examples_out/sweep)")
    args = ap.parse_args()

    out = Path(args.out)
    out.mkdir(parents=True, exist_ok=True)
    sweep_file = out / "sweep.yaml"
    sweep_file.write_text("format: colloc_balance.sweep/1\ncases:\n"
                          f"  - {{problem: {PROBLEMS / 'set1_com.yaml'}}}\n"
                          f"  - {{problem: {PROBLEMS / 'set1_trunk.yaml'}}}\n"
                          f"  - {{problem: {PROBLEMS / 'set2_cond4.yaml'}, warm_start: set1_com}}\n")
    summaries = cb.run_sweep(sweep_file, out, intervals=args.intervals, overrides={"mesh.convergence.enabled": False})
    for s in summaries:
        if "peaks" not in s:  # the case raised; its error file says why
            print(f"{s['case']:12s} crashed: see {s['solver']['error_file']}")
            continue
        p = s["peaks"]
        print(f"{s['case']:12s} trunk {p['trunk_deg']:6.2f} deg  hip {p['hip_flexion_deg']:6.2f} deg  "
              f"CoM {p['com_cm']:5.2f} cm  accepted: {s['acceptance']['forward']['accepted']}")
    for f in cb.make_report(out):
        print(f"wrote {f}")


if __name__ == "__main__":
    main()
