"""Command-line interface: thin wrappers that parse arguments and call the library."""
from __future__ import annotations

import argparse
import os
import sys
from pathlib import Path

DEFAULT_MODEL = Path(__file__).resolve().parent.parent / "models" / "gait2392_sagittal.yaml"


def _cmd_import_osim(args) -> int:
    from .model import osim_import  # opensim only: never import casadi here

    doc = osim_import.import_osim(args.osim, lean_deg=args.lean_deg, toe_length_m=args.toe_length_m,
                                  name=args.name)
    out = Path(args.out)
    out.parent.mkdir(parents=True, exist_ok=True)
    out.write_text(osim_import.dump_model_yaml(doc))
    print(f"wrote {out}")
    return 0


def _cmd_check_model(args) -> int:
    from .validation import check_model

    ok = check_model.run(args.model, args.osim, n_samples=args.samples, seed=args.seed)
    return 0 if ok else 1


def _cmd_stand(args) -> int:
    from .model.schema import load_model
    from . import standing

    model = load_model(args.model)
    sol = standing.solve_standing(model)
    print(standing.format_standing(model, sol))
    return 0 if sol.success else 1


def _cmd_solve(args) -> int:
    from .case import run_case
    from .problem import load_problem

    problem = load_problem(args.problem)
    if args.intervals:
        problem = problem.with_intervals(args.intervals)
    _, summ = run_case(problem, args.out, print_level=args.print_level)
    a = summ["acceptance"]
    return 0 if summ["solver"]["success"] and a["collocation"]["accepted"] and a["forward"]["accepted"] else 1


def _cmd_sweep(args) -> int:
    from .sweep import run_sweep

    if args.backend == "dask" and not args.scheduler:
        raise ValueError("--backend dask needs --scheduler ADDRESS (e.g. tcp://10.0.0.5:8786)")
    summaries = run_sweep(args.sweep, args.out, workers=args.workers, intervals=args.intervals,
                          backend=args.backend, scheduler=args.scheduler)
    ok = [s for s in summaries if s["solver"]["success"]]
    print(f"{len(ok)}/{len(summaries)} cases solved")
    return 0 if len(ok) == len(summaries) else 1


def _cmd_report(args) -> int:
    from .report import make_report

    make_report(args.folder)
    return 0


def _cmd_continue(args) -> int:
    from .problem import load_problem
    from .sweep import run_continuation

    try:
        values = [float(v) for v in args.values.split(",") if v.strip()]
    except ValueError as exc:
        raise ValueError(f"--values {args.values!r}: expected comma-separated numbers, e.g. 10,50,100") from exc
    problem = load_problem(args.problem)
    if args.intervals:
        problem = problem.with_intervals(args.intervals)
    summaries = run_continuation(problem, args.param, values, args.out)
    return 0 if all(s["solver"]["success"] for s in summaries) else 1


def build_parser() -> argparse.ArgumentParser:
    p = argparse.ArgumentParser(prog="colloc-balance", description=__doc__)
    sub = p.add_subparsers(dest="command", required=True)

    imp = sub.add_parser("import-osim", help="reduce a gait2392 .osim file to a sagittal model file")
    imp.add_argument("osim", help="OpenSim model file (.osim)")
    imp.add_argument("--out", required=True, help="model YAML to write, e.g. models/gait2392_sagittal.yaml")
    imp.add_argument("--lean-deg", type=float, default=5.0,
                     help="initial forward lean at the ankle, compensated at the hip (deg, default 5)")
    imp.add_argument("--toe-length-m", type=float, default=0.05,
                     help="toe tip ahead of the mtp joint (m, default 0.05)")
    imp.add_argument("--name", default=None, help="model name (default: <osim stem>_sagittal)")
    imp.set_defaults(func=_cmd_import_osim)

    chk = sub.add_parser("check-model", help="compare a model file against OpenSim")
    chk.add_argument("model", help="model YAML file")
    chk.add_argument("--osim", required=True, help="the .osim file the model was imported from")
    chk.add_argument("--samples", type=int, default=50, help="random postures/states per check (default 50)")
    chk.add_argument("--seed", type=int, default=1, help="random seed (default 1)")
    chk.set_defaults(func=_cmd_check_model)

    so = sub.add_parser("solve", help="solve one problem file, re-check it by forward simulation, write results")
    so.add_argument("problem", help="problem YAML, e.g. problems/set1_com.yaml")
    so.add_argument("--out", default="results", help="output folder; the case goes to OUT/<case>/ (default results)")
    so.add_argument("--intervals", type=int, default=None, help="override mesh.intervals")
    so.add_argument("--print-level", type=int, default=None, help="Ipopt print level (default from the problem, 5)")
    so.set_defaults(func=_cmd_solve)

    sw = sub.add_parser("sweep", help="solve every case of a sweep file in continuation order (resumable)")
    sw.add_argument("sweep", help="sweep YAML, e.g. problems/table2.yaml")
    sw.add_argument("--out", default="results", help="output folder (default results)")
    sw.add_argument("--workers", type=int, default=1, help="parallel worker processes (default 1)")
    sw.add_argument("--intervals", type=int, default=None, help="override mesh.intervals of every case")
    sw.add_argument("--backend", choices=("local", "dask"), default="local",
                    help="local worker processes (default) or a Dask distributed cluster")
    sw.add_argument("--scheduler", default=None, help="Dask scheduler address, e.g. tcp://host:8786")
    sw.set_defaults(func=_cmd_sweep)

    co = sub.add_parser("continue", help="walk one weight through values with one NLP, warm-starting each point")
    co.add_argument("problem", help="problem YAML")
    co.add_argument("--param", required=True, help="weight to vary: k_x, k_theta or k_mu")
    co.add_argument("--values", required=True, help="comma-separated values, e.g. 10,50,100,200")
    co.add_argument("--out", default="results", help="output folder (default results)")
    co.add_argument("--intervals", type=int, default=None, help="override mesh.intervals")
    co.set_defaults(func=_cmd_continue)

    rp = sub.add_parser("report", help="figures (PNG, PDF) and a Markdown table of a sweep's results")
    rp.add_argument("folder", help="the --out folder of a sweep")
    rp.set_defaults(func=_cmd_report)

    st = sub.add_parser("stand", help="quiet-standing static optimisation (least sum of squared activations)")
    st.add_argument("model", nargs="?", default=str(DEFAULT_MODEL), help="model YAML (default: shipped model)")
    st.set_defaults(func=_cmd_stand)
    return p


#: Arguments that are paths: resolved once, here, against the current directory, and passed on
#: absolute (the OpenSim worker and the sweep workers run in other directories).
PATH_ARGS = ("osim", "out", "model", "problem", "sweep", "folder")


def resolve_paths(args: argparse.Namespace) -> argparse.Namespace:
    for name in PATH_ARGS:
        value = getattr(args, name, None)
        if isinstance(value, str):
            setattr(args, name, str(Path(value).expanduser().resolve()))
    return args


def pin_threads(processes: int = 1) -> None:
    """A fixed number of OpenMP/BLAS threads per solving process (the machine's cores shared among
    ``processes``, unless the environment says otherwise), set before CasADi loads. With a fixed
    count two runs of a case give the same iterates bit for bit (measured on set1_com and
    set1_trunk, alone and with another solve running); a different count gives another, equally
    valid, path. Sharing the cores matters for sweeps: two workers of one thread each took the 23
    cases in 373 s, two of two threads each (oversubscribed) 502 s."""
    os.environ.setdefault("OMP_NUM_THREADS", str(max(1, (os.cpu_count() or 1) // max(1, processes))))
    os.environ.setdefault("OMP_DYNAMIC", "FALSE")


def main(argv: list[str] | None = None) -> int:
    args = resolve_paths(build_parser().parse_args(argv))
    local_workers = args.workers if args.command == "sweep" and args.backend == "local" else 1
    pin_threads(local_workers)
    try:
        return int(args.func(args) or 0)
    except KeyboardInterrupt:
        print(f"interrupted: {_kept(args)}", file=sys.stderr)
        return 130
    except OSError as exc:  # FileNotFoundError included
        where = f"{exc.filename}: " if getattr(exc, "filename", None) else ""
        print(f"error: {where}{exc.strerror or exc}", file=sys.stderr)
        return 2
    except (ValueError, RuntimeError) as exc:
        print(f"error: {exc}", file=sys.stderr)
        return 2


def _kept(args) -> str:
    """What an interrupted command kept, for the user."""
    if args.command == "sweep":
        from .sweep import finished_cases, load_sweep

        try:
            cases = load_sweep(args.sweep, args.intervals)
            done = finished_cases(args.out, cases)
        except Exception:  # noqa: BLE001 - the message must not fail
            return f"finished cases are kept in {args.out}; run the same command to resume"
        return (f"{len(done)}/{len(cases)} cases finished and kept in {args.out}; run the same command to resume "
                "(finished cases are not solved again)")
    if args.command in ("solve", "continue"):
        return f"cases finished before the interruption are in {args.out}; the one being solved was not written"
    return "nothing was written"


if __name__ == "__main__":
    sys.exit(main())
