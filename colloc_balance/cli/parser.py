"""The command line's parser: every command, its arguments and help, and the reference page made from them."""
from __future__ import annotations

import argparse
import os

from colloc_balance.cli import commands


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


def _case_names(text: str) -> list[str]:
    """argparse type: comma-separated case names (whether the sweep file has them is checked when it is read)."""
    names = [n.strip() for n in text.split(",") if n.strip()]
    if not names:
        raise argparse.ArgumentTypeError(f"found {text!r}; expected case names, e.g. set1_com,set2_cond4")
    return names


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
    imp.set_defaults(func=commands.import_osim_command)


def _add_check_model_command(sub) -> None:
    chk = sub.add_parser("check-model", help="compare a model file against OpenSim")
    chk.add_argument("model", help="model YAML file")
    chk.add_argument("--osim", required=True, help="the .osim file the model was imported from")
    chk.add_argument("--samples", type=_count(1), default=50, help="random postures/states per check (default 50)")
    chk.add_argument("--seed", type=int, default=1, help="random seed (default 1)")
    chk.add_argument("--sagittal", default=None,
                     help="3D models: the sagittal model to compare with (default gait2392_sagittal.yaml beside it)")
    chk.set_defaults(func=commands.check_model_command)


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
    so.set_defaults(func=commands.solve_command)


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
    sw.add_argument("--cases", type=_case_names, default=None, metavar="NAME[,NAME...]",
                    help="solve only these cases of the sweep file and, unless --starts cold, the cases their warm "
                         "starts come from; the sweep's table keeps the other cases finished in --out")
    sw.add_argument("--first-mesh", choices=("own", "neighbour"), default="own",
                    help="with mesh convergence on, the mesh a warm-started case's starts are solved on: own "
                         "(default): the problem's own first mesh (mesh.intervals); neighbour: the coarser of the two "
                         "meshes on which its warm_start case's loop ended")
    _add_set(sw)
    _add_no_figures(sw)
    _add_print_level(sw, 0)
    sw.set_defaults(func=commands.sweep_command)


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
    se.set_defaults(func=commands.sensitivity_command)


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
    po.set_defaults(func=commands.population_command)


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
    co.set_defaults(func=commands.continue_command)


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
    rb.set_defaults(func=commands.robustness_command)


def _add_report_command(sub) -> None:
    rp = sub.add_parser("report", help="figures (PNG, PDF) and a Markdown table of a sweep's results")
    rp.add_argument("folder", nargs="+", help="the --out folder of a sweep; several folders (variants of the same "
                    "cases, e.g. sweeps under different --set overrides) are put side by side")
    rp.add_argument("--out", default=None, help="where the report goes (default: FOLDER/report for one folder, "
                    "variants_report beside the first folder for several)")
    rp.set_defaults(func=commands.report_command)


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
    sl.set_defaults(func=commands.stabilise_command)


def _add_stand_command(sub) -> None:
    st = sub.add_parser("stand", help="quiet-standing static optimisation (least sum of squared activations)")
    st.add_argument("model", nargs="?", default=None, help="model YAML (default: the shipped sagittal model)")
    st.add_argument("--min-activation", type=float, default=None,
                    help="the smallest activation of every muscle (default 0.01); higher is co-contraction, as "
                         "the problem key delay.standing_min_activation")
    st.set_defaults(func=commands.stand_command)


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
