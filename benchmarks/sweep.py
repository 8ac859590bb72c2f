"""Whole-sweep wall time and total Ipopt iterations: cold starts vs continuation, 1 and 2 workers.

    python benchmarks/sweep.py [problems/table2.yaml] [--intervals N] [--workers 1,2] [--out DIR]

Continuation uses the sweep file's warm_start links; "cold" drops them. Each configuration runs
into its own fresh folder (nothing is resumed).
"""
from __future__ import annotations

import argparse
import json
import resource
import shutil
import tempfile
import time
from pathlib import Path

import yaml

from colloc_balance.studies.sweep import run_sweep

ROOT = Path(__file__).resolve().parent.parent


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__)
    ap.add_argument("sweep", nargs="?", default=str(ROOT / "problems" / "table2.yaml"))
    ap.add_argument("--intervals", type=int, default=None)
    ap.add_argument("--workers", default="1,2")
    ap.add_argument("--out", default=None, help="keep the result folders here (default: a temporary folder)")
    ap.add_argument("--starts", default="cold,continuation", help="which of cold, continuation to run")
    args = ap.parse_args()
    sweep = Path(args.sweep).resolve()
    doc = yaml.safe_load(sweep.read_text())
    cold = dict(doc, cases=[{"problem": str(sweep.parent / c["problem"])} for c in doc["cases"]])
    warm = dict(doc, cases=[dict(c, problem=str(sweep.parent / c["problem"])) for c in doc["cases"]])
    base = Path(args.out) if args.out else Path(tempfile.mkdtemp(prefix="cb_sweep_bench_"))
    rows = []
    for label, content in [(k, v) for k, v in (("cold", cold), ("continuation", warm)) if k in args.starts.split(",")]:
        f = base / f"{label}.yaml"
        base.mkdir(parents=True, exist_ok=True)
        f.write_text(yaml.safe_dump(content))
        for w in [int(x) for x in args.workers.split(",")]:
            out = base / f"{label}_{w}w"
            shutil.rmtree(out, ignore_errors=True)
            t = time.perf_counter()
            summ = run_sweep(f, out, workers=w, intervals=args.intervals, log=lambda *a: None)
            wall = time.perf_counter() - t
            its = sum(sum(a["iterations"] for a in s.get("attempts", [])) for s in summ)  # a crashed case has none
            ok = sum(s["solver"]["success"] for s in summ)
            acc = sum(s["acceptance"]["collocation"]["accepted"] and s["acceptance"]["forward"]["accepted"]
                      for s in summ if "acceptance" in s)
            rows.append((label, w, wall, its, ok, acc, len(summ)))
            peak = resource.getrusage(resource.RUSAGE_CHILDREN).ru_maxrss / 1024
            print(f"{label:<13} {w} worker(s): {wall:8.1f} s, {its:6d} Ipopt iterations, {ok}/{len(summ)} solved, "
                  f"{acc} passing both acceptance checks; peak memory of a worker {peak:.0f} MB, of this process "
                  f"{resource.getrusage(resource.RUSAGE_SELF).ru_maxrss / 1024:.0f} MB", flush=True)
    (base / "benchmark.json").write_text(json.dumps(rows))


if __name__ == "__main__":
    main()
