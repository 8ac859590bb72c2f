"""The commands: each parses nothing itself (``parser`` did) and calls the library."""
from __future__ import annotations

import sys
from pathlib import Path


def import_osim_command(args) -> int:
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


def check_model_command(args) -> int:
    from colloc_balance.opensim import check_model

    ok = check_model.run(args.model, args.osim, n_samples=args.samples, seed=args.seed, sagittal=args.sagittal)
    return 0 if ok else 1


def stand_command(args) -> int:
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


def stabilise_command(args) -> int:
    import numpy as np

    from colloc_balance.problem.problem_file import load_problem, read_raw
    from colloc_balance.solver.standing_law import CHECK_NODES, StartLawError, find_standing_law

    over = overrides_of(args)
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


def solve_command(args) -> int:
    from colloc_balance.studies.case import run_case
    from colloc_balance.problem.problem_file import load_problem

    problem = load_problem(args.problem, overrides_of(args))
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


def sweep_command(args) -> int:
    from colloc_balance.studies.sweep import run_sweep

    _check_backend(args)
    summaries = run_sweep(args.sweep, args.out, workers=args.workers, intervals=args.intervals,
                          backend=args.backend, scheduler=args.scheduler, overrides=overrides_of(args),
                          starts=args.starts, multistart=args.multistart, first_mesh=args.first_mesh,
                          print_level=args.print_level, only=args.cases)
    ok = [s for s in summaries if s["solver"]["success"]]
    print(f"{len(ok)}/{len(summaries)} cases solved")
    return 0 if len(ok) == len(summaries) else 1


def robustness_command(args) -> int:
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


def overrides_of(args) -> dict:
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


def sensitivity_command(args) -> int:
    from colloc_balance.studies.sensitivity import parse_values, run_sensitivity

    values = parse_values(args.values, args.range)
    rows = run_sensitivity(args.problem, args.param, values, args.out, overrides=overrides_of(args),
                           intervals=args.intervals, local=not args.no_local_derivatives,
                           print_level=args.print_level)
    ok = [r for r in rows if r["success"]]
    print(f"{len(ok)}/{len(rows)} points solved; "
          f"{sum(bool(r['collocation_accepted'] and r['forward_accepted']) for r in rows)} accepted by both verdicts")
    return 0 if len(ok) == len(rows) else 1


def population_command(args) -> int:
    from colloc_balance.studies.population import run_population

    _check_backend(args)
    results = run_population(args.population, args.out, workers=args.workers, intervals=args.intervals,
                             backend=args.backend, scheduler=args.scheduler, overrides=overrides_of(args),
                             print_level=args.print_level)
    n = sum(len(v) for v in results.values())
    ok = sum(s["solver"]["success"] for v in results.values() for s in v)
    print(f"{ok}/{n} subject-cases solved")
    return 0 if ok == n else 1


def report_command(args) -> int:
    from colloc_balance.output.report import make_report, make_variants_report

    if len(args.folder) == 1:  # --out only says where the report goes
        make_report(args.folder[0], out=args.out)
    else:
        make_variants_report(args.folder, args.out or str(Path(args.folder[0]).parent / "variants_report"))
    return 0


def continue_command(args) -> int:
    from colloc_balance.studies.sensitivity import parse_values
    from colloc_balance.studies.continuation import run_continuation

    summaries = run_continuation(args.problem, args.param, parse_values(args.values, None), args.out,
                                 overrides=overrides_of(args), intervals=args.intervals, print_level=args.print_level)
    return 0 if all(s["solver"]["success"] for s in summaries) else 1
