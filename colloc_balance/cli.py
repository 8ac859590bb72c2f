"""Command-line interface: thin wrappers that parse arguments and call the library."""
from __future__ import annotations

import argparse
import os
import signal
import sys
import threading
import time
from pathlib import Path


DESCRIPTION = """\
Predict how a person keeps balance when the floor slides under their feet: muscle excitations that
minimise a weighted cost of CoM excursion, trunk tilt and effort, found by direct collocation on a
gait2392 musculoskeletal model and re-checked by forward simulation (Versteeg et al. 2016, J Biomech
49(14):3230-3237)."""

EXAMPLES = """\
examples:
  colloc-balance solve problems/set1_com.yaml                     one case, mesh converged, verified
  colloc-balance solve problems/set1_com.yaml --set mesh.convergence.enabled=false
                                                                  the first mesh only: a quick look
  colloc-balance sweep problems/table2.yaml --workers 2           the study's 23 cases (resumable)
  colloc-balance report results                                   the study's figures of a sweep
  colloc-balance continue problems/set2_cond1.yaml --param k_theta --values 10,50,100

'colloc-balance COMMAND --help' gives each command's flags."""


def _cmd_import_osim(args) -> int:
    from colloc_balance.opensim import osim_import  # opensim only: never import casadi here

    if args.reduction == "3d":
        from colloc_balance.opensim import osim_import_3d

        doc = osim_import_3d.import_osim_3d(args.osim, lean_deg=args.lean_deg, toe_length_m=args.toe_length_m,
                                            name=args.name)
    else:
        doc = osim_import.import_osim(args.osim, lean_deg=args.lean_deg, toe_length_m=args.toe_length_m,
                                      name=args.name)
    out = Path(args.out)
    out.parent.mkdir(parents=True, exist_ok=True)
    out.write_text(osim_import.dump_model_yaml(doc))
    print(f"wrote {out}")
    return 0


def _cmd_check_model(args) -> int:
    from colloc_balance.opensim import check_model

    ok = check_model.run(args.model, args.osim, n_samples=args.samples, seed=args.seed, sagittal=args.sagittal)
    return 0 if ok else 1


def _cmd_stand(args) -> int:
    from colloc_balance.model.schema import load_model
    from colloc_balance.transcription import standing

    from colloc_balance.problem.shipped import shipped_model

    model = load_model(args.model or shipped_model())
    floor = standing.MIN_ACTIVATION if args.min_activation is None else args.min_activation
    if not 0.0 < floor < 1.0:
        print(f"error: --min-activation {floor}: give a value between 0 and 1 (default {standing.MIN_ACTIVATION})",
              file=sys.stderr)
        return 2
    sol = standing.solve_standing(model, min_activation=floor)
    print(standing.format_standing(model, sol))
    return 0 if sol.success else 1


def _cmd_stabilise(args) -> int:
    import numpy as np

    from colloc_balance.problem.problem_file import load_problem, read_raw
    from colloc_balance.solver.standing_law import CHECK_NODES, StartLawError, find_standing_law

    over = _overrides(args)
    control = read_raw(Path(args.problem)).get("control") or {}
    if isinstance(control, dict) and control.get("standing_law") is not None:
        # the search does not read a standing law (the problem may name the very file it is about to write)
        over = {**over, "control.standing_law": None, "control.start": "open_loop_fit", "control.gain_signals": None}
    problem = load_problem(args.problem, over)
    out = Path(args.out)
    if out.suffix != ".npz":
        print(f"error: --out {out}: give a file name ending in .npz", file=sys.stderr)
        return 2
    out.parent.mkdir(parents=True, exist_ok=True)
    try:
        law = find_standing_law(problem, rounds=args.rounds, nodes=args.nodes, start_law=args.start_from)
    except StartLawError as exc:
        print(f"error: --from {args.start_from}: {exc}", file=sys.stderr)
        return 2
    law.save(out)
    verdict = "holds quiet standing" if law.holds_standing else "does NOT hold quiet standing (none found)"
    print(f"standing law of {len(law.signals)} signals x {law.gains.shape[0]} excitations: rightmost root "
          f"{law.rightmost_root_1_s:+.3f} /s on {CHECK_NODES} Chebyshev nodes (quiet standing alone {law.open_loop_root_1_s:.3f} "
          f"/s), largest |gain| {np.max(np.abs(law.gains)):.3f} per signal scale: {verdict}; {law.time_s:.0f} s")
    print(f"wrote {out} (use it as control.standing_law)")
    return 0 if law.holds_standing else 1


def _cmd_solve(args) -> int:
    from colloc_balance.studies.case import run_case
    from colloc_balance.problem.problem_file import load_problem

    problem = load_problem(args.problem, _overrides(args))
    if args.intervals:
        problem = problem.with_intervals(args.intervals)
    if problem.family:  # several platform profiles, one feedback law
        from colloc_balance.studies.family import run_family

        gains, members = None, None
        starts = args.start_from or []  # on the command line: before the file's family_start
        try:
            if not starts and problem.family_start == "alone":  # every profile alone first, kept when finished
                from colloc_balance.studies.family import member_folders, solve_profiles_alone

                starts = solve_profiles_alone(problem, args.out, print_level=args.print_level)
                members = member_folders(problem, starts)
            elif len(starts) == 1:  # every profile starts on its own replay of that case's law
                from colloc_balance.studies.family import law_of_case

                gains = law_of_case(problem, starts[0])
            elif starts:  # every profile starts on its own optimum, solved alone
                from colloc_balance.studies.family import member_folders

                members = member_folders(problem, starts)  # one per profile, checked there
        except (ValueError, FileNotFoundError) as exc:
            print(f"error: {exc}", file=sys.stderr)
            return 2
        fam = run_family(problem, args.out, print_level=args.print_level, law_gains=gains, members=members)
        return 0 if fam["success"] and all(r["collocation_accepted"] and r["forward_accepted"]
                                           for r in fam["profiles"]) else 1
    guess = None
    if args.start_from and len(args.start_from) > 1:
        print(f"error: --start-from given {len(args.start_from)} times; a single case starts from one folder (several "
              "are for a family of profiles, one per profile)", file=sys.stderr)
        return 2
    if args.start_from:
        from colloc_balance.studies.case import start_from_case

        try:
            guess = start_from_case(problem, args.start_from[0])
        except (ValueError, FileNotFoundError) as exc:
            print(f"error: {exc}", file=sys.stderr)
            return 2
    _, summ = run_case(problem, args.out, guess=guess, print_level=args.print_level)
    a = summ["acceptance"]
    conv = summ["mesh"].get("convergence")
    converged = conv is None or conv["converged"]  # asked for and not reached: the figures are the mesh's
    return 0 if summ["solver"]["success"] and a["collocation"]["accepted"] and a["forward"]["accepted"] \
        and converged else 1


def _cmd_sweep(args) -> int:
    from colloc_balance.studies.sweep import run_sweep

    _check_backend(args)
    summaries = run_sweep(args.sweep, args.out, workers=args.workers, intervals=args.intervals,
                          backend=args.backend, scheduler=args.scheduler, overrides=_overrides(args),
                          starts=args.starts, multistart=args.multistart, first_mesh=args.first_mesh,
                          print_level=args.print_level)
    ok = [s for s in summaries if s["solver"]["success"]]
    print(f"{len(ok)}/{len(summaries)} cases solved")
    return 0 if len(ok) == len(summaries) else 1


def _cmd_robustness(args) -> int:
    from colloc_balance.studies.case import write_robustness

    profiles = [(f"--profile {text}", _profile_keys(text)) for text in args.profile]
    variation = args.variation if args.variation is not None else (None if profiles else 0.2)
    for folder in args.case:
        print(f"{folder}:")
        write_robustness(folder, variation, profiles=profiles, out_dir=args.out)
    return 0


def _profile_keys(text: str) -> dict:
    """``--profile peak_acceleration_g=0.25,peak_velocity_cm_s=30`` -> {perturbation key: value}; a trace's file is
    taken relative to the current directory."""
    from colloc_balance.problem.problem_file import PATH_KEYS
    from colloc_balance.problem.dotted import parse_assignment

    out = {}
    for part in text.split(","):
        try:
            key, value = parse_assignment(part)
        except ValueError as exc:
            raise ValueError(f"--profile {exc} (perturbation keys, e.g. peak_acceleration_g=0.25,"
                             "peak_velocity_cm_s=30)") from exc
        if f"perturbation.{key}" in PATH_KEYS and isinstance(value, str):
            value = str(Path(value).expanduser().resolve())
        out[key] = value
    return out


def _check_backend(args) -> None:
    if args.backend == "dask" and not args.scheduler:
        raise ValueError("--backend dask needs --scheduler ADDRESS (e.g. tcp://10.0.0.5:8786)")


def _overrides(args) -> dict:
    """``--set KEY=VALUE`` flags -> {dotted key: value}."""
    from colloc_balance.problem.problem_file import PATH_KEYS
    from colloc_balance.problem.dotted import parse_assignment

    out = {}
    for a in getattr(args, "set", None) or []:
        try:
            key, value = parse_assignment(a)
        except ValueError as exc:
            raise ValueError(f"--set {exc}") from exc
        if key in PATH_KEYS and isinstance(value, str):  # a file named on the command line: from here
            value = str(Path(value).expanduser().resolve())
        out[key] = value
    return out


def _cmd_sensitivity(args) -> int:
    from colloc_balance.studies.sensitivity import parse_values, run_sensitivity

    values = parse_values(args.values, args.range)
    rows = run_sensitivity(args.problem, args.param, values, args.out, overrides=_overrides(args),
                           intervals=args.intervals, local=not args.no_local_derivatives,
                           print_level=args.print_level)
    ok = [r for r in rows if r["success"]]
    print(f"{len(ok)}/{len(rows)} points solved; "
          f"{sum(bool(r['collocation_accepted'] and r['forward_accepted']) for r in rows)} accepted by both verdicts")
    return 0 if len(ok) == len(rows) else 1


def _cmd_population(args) -> int:
    from colloc_balance.studies.population import run_population

    _check_backend(args)
    results = run_population(args.population, args.out, workers=args.workers, intervals=args.intervals,
                             backend=args.backend, scheduler=args.scheduler, overrides=_overrides(args),
                             print_level=args.print_level)
    n = sum(len(v) for v in results.values())
    ok = sum(s["solver"]["success"] for v in results.values() for s in v)
    print(f"{ok}/{n} subject-cases solved")
    return 0 if ok == n else 1


def _cmd_report(args) -> int:
    from colloc_balance.output.report import make_report, make_variants_report

    if len(args.folder) == 1:  # --out only says where the report goes
        make_report(args.folder[0], out=args.out)
    else:
        make_variants_report(args.folder, args.out or str(Path(args.folder[0]).parent / "variants_report"))
    return 0


def _cmd_continue(args) -> int:
    from colloc_balance.studies.sensitivity import parse_values
    from colloc_balance.studies.continuation import run_continuation

    summaries = run_continuation(args.problem, args.param, parse_values(args.values, None), args.out,
                                 overrides=_overrides(args), intervals=args.intervals, print_level=args.print_level)
    return 0 if all(s["solver"]["success"] for s in summaries) else 1


def _add_set(parser: argparse.ArgumentParser) -> None:
    parser.add_argument("--set", action="append", default=[], metavar="KEY=VALUE",
                        help="override a problem key for this run (dotted, e.g. effort_scale=81000, "
                             "delay.duration_s=0.12, model_overrides.strength_scale=0.7); repeatable")


def _count(lowest: int, highest: int | None = None):
    """argparse type: an integer >= ``lowest`` (and <= ``highest``; a bad number is refused like a bad key in a
    file)."""
    expected = f"an integer >= {lowest}" if highest is None else f"an integer from {lowest} to {highest}"

    def parse(text: str) -> int:
        try:
            v = int(text)
        except ValueError:
            raise argparse.ArgumentTypeError(f"found {text!r}; expected {expected}") from None
        if v < lowest or (highest is not None and v > highest):
            raise argparse.ArgumentTypeError(f"found {v}; expected {expected}")
        return v
    return parse


def _add_print_level(parser: argparse.ArgumentParser, default: int | None) -> None:
    parser.add_argument("--print-level", type=_count(0, 12), default=default,
                        help="Ipopt's output of every solve, 0 (none) to 12 (default: "
                        + ("the problem file's solver.print_level, 5)" if default is None else
                           f"{default}, the progress lines alone; with several workers their outputs interleave)"))


def _number_in(low: float, high: float, what: str):
    """argparse type: a number strictly between ``low`` and ``high`` (``what`` it is, for the message)."""
    def parse(text: str) -> float:
        try:
            v = float(text)
        except ValueError:
            raise argparse.ArgumentTypeError(f"found {text!r}; expected {what}") from None
        if not low < v < high:
            raise argparse.ArgumentTypeError(f"found {v:g}; expected {what}")
        return v
    return parse


def _add_no_figures(parser: argparse.ArgumentParser) -> None:
    parser.add_argument("--no-figures", action="store_true",
                        help="write every case's data files and page but not its figures and animation "
                             "(trajectories.png, motion.gif, gains.png, feedback_contributions.png), for large "
                             "batches; environment: COLLOC_BALANCE_FIGURES=none")


def build_parser() -> argparse.ArgumentParser:
    """The command line: one sub-command per job, each added by its own function below."""
    from colloc_balance.version import __version__

    p = argparse.ArgumentParser(prog="colloc-balance", description=DESCRIPTION, epilog=EXAMPLES,
                                formatter_class=argparse.RawDescriptionHelpFormatter)
    p.add_argument("--version", action="version", version=f"colloc-balance {__version__}")
    sub = p.add_subparsers(dest="command", required=True, metavar="COMMAND")
    _add_import_osim_command(sub)
    _add_check_model_command(sub)
    _add_solve_command(sub)
    _add_sweep_command(sub)
    _add_sensitivity_command(sub)
    _add_population_command(sub)
    _add_continue_command(sub)
    _add_robustness_command(sub)
    _add_report_command(sub)
    _add_stabilise_command(sub)
    _add_stand_command(sub)
    return p


def _add_import_osim_command(sub) -> None:
    imp = sub.add_parser("import-osim", help="reduce a gait2392 .osim file to a model file (sagittal or 3D)")
    imp.add_argument("osim", help="OpenSim model file (.osim)")
    imp.add_argument("--reduction", choices=("sagittal", "3d"), default="sagittal",
                     help="sagittal: one lumped leg in the sagittal plane (default); 3d: pelvis free, both legs, "
                          "92 muscles, feet held on the platform")
    imp.add_argument("--out", required=True, help="model YAML to write, e.g. models/gait2392_sagittal.yaml")
    imp.add_argument("--lean-deg", type=_number_in(-30.0, 30.0, "an angle in deg between -30 and 30"), default=5.0,
                     help="initial forward lean at the ankle, compensated at the hip (deg, default 5)")
    imp.add_argument("--toe-length-m", type=_number_in(0.0, 0.5, "a length in m between 0 and 0.5"), default=0.05,
                     help="toe tip ahead of the mtp joint (m, default 0.05)")
    imp.add_argument("--name", default=None, help="model name (default: <osim stem>_sagittal or <osim stem>_3d)")
    imp.set_defaults(func=_cmd_import_osim)


def _add_check_model_command(sub) -> None:
    chk = sub.add_parser("check-model", help="compare a model file against OpenSim")
    chk.add_argument("model", help="model YAML file")
    chk.add_argument("--osim", required=True, help="the .osim file the model was imported from")
    chk.add_argument("--samples", type=_count(1), default=50, help="random postures/states per check (default 50)")
    chk.add_argument("--seed", type=int, default=1, help="random seed (default 1)")
    chk.add_argument("--sagittal", default=None,
                     help="3D models: the sagittal model to compare with (default gait2392_sagittal.yaml beside it)")
    chk.set_defaults(func=_cmd_check_model)


def _add_solve_command(sub) -> None:
    so = sub.add_parser("solve", help="solve one problem file, re-check it by forward simulation, write results")
    so.add_argument("problem", help="problem YAML, e.g. problems/set1_com.yaml, or a shipped problem's name, e.g. "
                    "set1_com or 3d/set1_com")
    so.add_argument("--out", default="results", help="output folder; the case goes to OUT/<case>/ (default results)")
    so.add_argument("--intervals", type=_count(3), default=None, help="override mesh.intervals")
    _add_print_level(so, None)
    so.add_argument("--start-from", metavar="CASE_DIR", action="append", default=None,
                    help="start from a finished case folder of this problem (e.g. another weighting's), warm, on "
                         "that case's mesh; a family of profiles starts every profile on its own replay of that "
                         "case's feedback law, or, given once per profile (in the file's order), every profile on "
                         "its own optimum solved alone, one set of gains fitted to all of them (before the "
                         "file's family_start)")
    _add_set(so)
    _add_no_figures(so)
    so.set_defaults(func=_cmd_solve)


def _add_sweep_command(sub) -> None:
    sw = sub.add_parser("sweep", help="solve every case of a sweep file in continuation order (resumable)")
    sw.add_argument("sweep", help="sweep YAML, e.g. problems/table2.yaml, or a shipped sweep's name, e.g. table2 or "
                    "3d/table2")
    sw.add_argument("--out", default="results", help="output folder (default results)")
    sw.add_argument("--workers", type=_count(1), default=1, help="parallel worker processes (default 1)")
    sw.add_argument("--intervals", type=_count(3), default=None, help="override mesh.intervals of every case")
    sw.add_argument("--backend", choices=("local", "dask"), default="local",
                    help="local worker processes (default) or a Dask distributed cluster")
    sw.add_argument("--scheduler", default=None, help="Dask scheduler address, e.g. tcp://host:8786")
    sw.add_argument("--starts", choices=("both", "continuation", "cold"), default="both",
                    help="both (default): every case from its warm_start neighbour's optimum and from the default "
                         "guess, the lower objective kept; continuation: the neighbour's, the default guess only "
                         "when it fails; cold: the default guess only")
    sw.add_argument("--multistart", type=_count(0), default=0, metavar="K",
                    help="also K random starts per case (free excitations drawn in [lower bound, 0.5], seeds 1..K)")
    sw.add_argument("--first-mesh", choices=("own", "neighbour"), default="own",
                    help="with mesh convergence on, the mesh a warm-started case's starts are solved on: own "
                         "(default): the problem's own first mesh (mesh.intervals); neighbour: the coarser of the two "
                         "meshes on which its warm_start case's loop ended")
    _add_set(sw)
    _add_no_figures(sw)
    _add_print_level(sw, 0)
    sw.set_defaults(func=_cmd_sweep)


def _add_sensitivity_command(sub) -> None:
    se = sub.add_parser("sensitivity", help="walk one problem or model constant through values: each point solved, "
                        "verified and written, with sensitivity.csv and a plot")
    se.add_argument("problem", help="problem YAML")
    se.add_argument("--param", required=True, help="dotted key: effort_scale, weights.k_theta, delay.duration_s, "
                    "bounds.activation.1, terminal_weights.k_vf, model_overrides.strength_scale, ...")
    se.add_argument("--values", default=None, help="comma-separated values, e.g. 1000,3000,10000")
    se.add_argument("--range", default=None, help="LO:HI:N[:log], e.g. 1000:300000:8:log")
    se.add_argument("--out", default="results", help="output folder (default results)")
    se.add_argument("--intervals", type=_count(3), default=None, help="override mesh.intervals")
    se.add_argument("--no-local-derivatives", action="store_true", help="skip the exact local derivatives at each "
                    "point (cost weights and effort scale only), which take extra time at every point")
    _add_set(se)
    _add_no_figures(se)
    _add_print_level(se, 0)
    se.set_defaults(func=_cmd_sensitivity)


def _add_population_command(sub) -> None:
    po = sub.add_parser("population", help="solve every subject (override set) x case of a population file "
                        "(resumable) and report the spread of the peaks")
    po.add_argument("population", help="population YAML, e.g. problems/population_example.yaml")
    po.add_argument("--out", default="results/population",
                    help="output folder: one subfolder per subject, population.csv and report/ beside them (default "
                         "results/population, so that a sweep's case folders in results stay apart)")
    po.add_argument("--workers", type=_count(1), default=1, help="parallel worker processes (default 1)")
    po.add_argument("--intervals", type=_count(3), default=None, help="override mesh.intervals of every case")
    po.add_argument("--backend", choices=("local", "dask"), default="local", help="where cases run (default local)")
    po.add_argument("--scheduler", default=None, help="Dask scheduler address, e.g. tcp://host:8786")
    _add_set(po)
    _add_no_figures(po)
    _add_print_level(po, 0)
    po.set_defaults(func=_cmd_population)


def _add_continue_command(sub) -> None:
    co = sub.add_parser("continue", help="walk one cost weight through values with one NLP, each point warm-started "
                        "from its neighbour, from the problem's own value; resumable (the sensitivity walk of "
                        "weights.W without local derivatives)")
    co.add_argument("problem", help="problem YAML")
    co.add_argument("--param", required=True, help="weight to vary: k_x, k_theta or k_mu")
    co.add_argument("--values", required=True, help="comma-separated values, e.g. 10,50,100,200")
    co.add_argument("--out", default="results", help="output folder (default results)")
    co.add_argument("--intervals", type=_count(3), default=None, help="override mesh.intervals")
    _add_set(co)
    _add_no_figures(co)
    _add_print_level(co, 0)
    co.set_defaults(func=_cmd_continue)


def _add_robustness_command(sub) -> None:
    rb = sub.add_parser("robustness", help="replay finished cases on platform profiles they were not optimised for "
                        "(peak acceleration and velocity -/+ VARIATION): a feedback law through itself, an open-loop "
                        "optimum as it is and stabilised")
    rb.add_argument("case", nargs="+", help="case folders, e.g. results/set1_com results/set1_com_feedback")
    rb.add_argument("--variation", type=_number_in(0.0, 1.0, "a fraction between 0 and 1, e.g. 0.2"), default=None,
                    help="relative change of each profile peak (default 0.2; with --profile, only when given)")
    rb.add_argument("--profile", action="append", default=[], metavar="KEY=VALUE[,KEY=VALUE...]",
                    help="one more profile to replay on: the case's own perturbation with these keys changed, e.g. "
                         "peak_acceleration_g=0.25,peak_velocity_cm_s=30 or type=trace,file=walk.csv; repeatable")
    rb.add_argument("--out", default=None, help="write each case's robustness.json and robustness.csv into "
                    "OUT/<case folder name>/ (default: into the case folder itself)")
    rb.set_defaults(func=_cmd_robustness)


def _add_report_command(sub) -> None:
    rp = sub.add_parser("report", help="figures (PNG, PDF) and a Markdown table of a sweep's results")
    rp.add_argument("folder", nargs="+", help="the --out folder of a sweep; several folders (variants of the same "
                    "cases, e.g. sweeps under different --set overrides) are put side by side")
    rp.add_argument("--out", default=None, help="where the report goes (default: FOLDER/report for one folder, "
                    "variants_report beside the first folder for several)")
    rp.set_defaults(func=_cmd_report)


def _add_stabilise_command(sub) -> None:
    sl = sub.add_parser("stabilise", help="search a linear delayed law of a feedback problem's signals that holds "
                        "quiet standing (its rightmost root left of 0) and write it for control.standing_law")
    sl.add_argument("problem", help="a delayed-feedback problem YAML (its signals, delay and standing are used)")
    sl.add_argument("--out", required=True, help="the law's file, e.g. results/standing_law.npz")
    sl.add_argument("--rounds", type=_count(1), default=10, help="shift reductions of 20 quasi-Newton steps (default 10)")
    sl.add_argument("--nodes", type=_count(2), default=6, help="Chebyshev nodes of the search (default 6; the "
                    "root is re-checked on 24)")
    sl.add_argument("--from", dest="start_from", default=None, metavar="LAW.npz", help="go on from this law (a "
                    "file stabilise wrote for the same problem) instead of from zero gains, e.g. for more rounds")
    _add_set(sl)
    sl.set_defaults(func=_cmd_stabilise)


def _add_stand_command(sub) -> None:
    st = sub.add_parser("stand", help="quiet-standing static optimisation (least sum of squared activations)")
    st.add_argument("model", nargs="?", default=None, help="model YAML (default: the shipped sagittal model)")
    st.add_argument("--min-activation", type=float, default=None,
                    help="the smallest activation of every muscle (default 0.01); higher is co-contraction, as "
                         "the problem key delay.standing_min_activation")
    st.set_defaults(func=_cmd_stand)


def cli_reference() -> str:
    """docs/reference/cli.md: every command with its arguments, defaults and help, from the parser itself
    (``tests/test_docs_reference.py`` fails when the committed file is stale)."""
    columns = os.environ.get("COLUMNS")
    os.environ["COLUMNS"] = "110"  # the usage lines wrap at the terminal's width: the same file on any terminal
    try:
        return _cli_reference_text(build_parser())
    finally:
        if columns is None:
            os.environ.pop("COLUMNS")
        else:
            os.environ["COLUMNS"] = columns


def _cli_reference_text(parser: argparse.ArgumentParser) -> str:
    sub = next(a for a in parser._actions if isinstance(a, argparse._SubParsersAction))
    helps = {a.dest: a.help for a in sub._choices_actions}
    out = ["# Command-line reference", "",
           "Generated from the argument parser (`python -c \"from colloc_balance.cli import cli_reference; "
           "print(cli_reference(), end='')\" > docs/reference/cli.md`); `colloc-balance COMMAND --help` says the "
           "same.", "", DESCRIPTION.replace("\n", " "), "",
           "`colloc-balance --version` prints the version.", ""]
    for name, cmd in sub.choices.items():
        out += [f"## {name}", "", helps.get(name, "") + ".", "", "```", cmd.format_usage().strip(), "```", "",
                "| argument | default | meaning |", "|---|---|---|"]
        for a in cmd._actions:
            if isinstance(a, argparse._HelpAction):
                continue
            flag = ", ".join(a.option_strings) or a.dest
            if a.option_strings and a.nargs != 0:
                flag += " " + (a.metavar or a.dest.upper())
            default = "" if a.default in (None, [], False) or a.required or a.default == argparse.SUPPRESS \
                else f"`{a.default}`"
            text = (a.help or "").replace("%%", "%").replace("|", "\\|")
            if a.choices:
                text += f" (one of: {', '.join(map(str, a.choices))})"
            if a.required and a.option_strings:
                text += " (required)"
            out.append(f"| `{flag}` | {default} | {text} |")
        out.append("")
    return "\n".join(out)


#: Arguments that are paths: resolved once, here, against the current directory, and passed on
#: absolute (the OpenSim worker and the sweep workers run in other directories).
PATH_ARGS = ("osim", "out", "model", "problem", "sweep", "folder", "population")


#: Arguments that may name a shipped file instead (``set1_com``, ``table2``: ``problem.shipped``).
SHIPPED_ARGS = ("problem", "sweep", "population")


def resolve_paths(args: argparse.Namespace) -> argparse.Namespace:
    from colloc_balance.problem.shipped import find_shipped

    for name in SHIPPED_ARGS:
        value = getattr(args, name, None)
        shipped = find_shipped(value) if isinstance(value, str) else None
        if shipped is not None:
            setattr(args, name, str(shipped))
    for name in PATH_ARGS:
        value = getattr(args, name, None)
        if isinstance(value, str):
            setattr(args, name, str(Path(value).expanduser().resolve()))
        elif isinstance(value, list):
            setattr(args, name, [str(Path(v).expanduser().resolve()) for v in value])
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


def follow_in_a_log_file() -> None:
    """Line-buffered stdout, so that the package's own lines reach a log file when they are printed, in order with
    Ipopt's iteration lines (which are not buffered by Python); a stream that cannot be reconfigured is left alone."""
    reconfigure = getattr(sys.stdout, "reconfigure", None)
    if reconfigure is not None:
        try:
            reconfigure(line_buffering=True)
        except (ValueError, OSError):  # a detached or closed stream
            pass


#: Seconds a Ctrl-C may take to stop a command before the process is ended outright.
INTERRUPT_GRACE_S = 5.0


def stop_outright_after_interrupt(args, grace_s: float = INTERRUPT_GRACE_S) -> None:
    """A Ctrl-C normally stops a command where Python next gets control; inside one long call into compiled code
    (building or factorising a large NLP) that can take long on a loaded machine. The interpreter's own signal
    handler writes the signal to a wake-up pipe at once, so a watcher thread sees it even then (CasADi's calls, the
    long ones, release the interpreter lock, so the thread runs beside them): if the command has
    not ended ``grace_s`` later, the process ends with status 130 (every result folder is written atomically, so
    nothing half-written is kept; a sweep's workers end with their parent)."""
    read_fd, write_fd = os.pipe()
    os.set_blocking(write_fd, False)
    try:
        signal.set_wakeup_fd(write_fd, warn_on_full_buffer=False)
    except ValueError:  # not the main thread: leave Ctrl-C as it is
        return

    def watch() -> None:
        while os.read(read_fd, 1) != bytes([signal.SIGINT]):
            pass
        time.sleep(grace_s)
        try:
            message = _kept(args)
        except Exception:  # noqa: BLE001 - the message must not stop the exit
            message = "finished results are kept"
        sys.stderr.write(f"interrupted: {message}\n")
        sys.stderr.flush()
        os._exit(130)

    threading.Thread(target=watch, name="interrupt-watch", daemon=True).start()


def main(argv: list[str] | None = None) -> int:
    """The ``colloc-balance`` command (``argv`` given: called from Python, e.g. a test, with Ctrl-C left as it is)."""
    args = resolve_paths(build_parser().parse_args(argv))
    if argv is None and args.command not in ("sweep", "population"):  # (those only schedule: they stop at once)
        stop_outright_after_interrupt(args)
    follow_in_a_log_file()
    local_workers = args.workers if args.command in ("sweep", "population") and args.backend == "local" else 1
    pin_threads(local_workers)
    try:
        if hasattr(args, "no_figures"):  # a command that writes case folders
            from colloc_balance.output.results import FIGURES_ENV, figures_wanted

            if args.no_figures:  # in the environment, so every worker process inherits it
                os.environ[FIGURES_ENV] = "none"
            figures_wanted()  # a bad COLLOC_BALANCE_FIGURES fails here, before any solve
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
        from colloc_balance.studies.sweep import finished_cases, load_sweep

        try:
            cases = load_sweep(args.sweep, args.intervals, _overrides(args))
            done = finished_cases(args.out, cases)
        except Exception:  # noqa: BLE001 - the message must not fail
            return f"finished cases are kept in {args.out}; run the same command to resume"
        return (f"{len(done)}/{len(cases)} cases finished and kept in {args.out}; run the same command to resume "
                "(finished cases are not solved again)")
    if args.command == "sensitivity":
        return f"finished points are kept in {args.out}; run the same command to resume"
    if args.command == "population":
        return f"every subject's finished cases are kept in {args.out}; run the same command to resume"
    if args.command in ("solve", "continue"):
        return f"cases finished before the interruption are in {args.out}; the one being solved was not written"
    return "nothing was written"


if __name__ == "__main__":
    sys.exit(main())
