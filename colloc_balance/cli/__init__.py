"""Command-line interface: thin wrappers that parse arguments and call the library.

``parser`` builds the ``colloc-balance`` command line (every command's arguments and help, and the reference page
made from them); ``commands`` holds what each command runs; this module is the entry point (``main``): the paths
resolved, the threads pinned, Ctrl-C and errors turned into a message and an exit status."""
from __future__ import annotations

import argparse
import os
import signal
import sys
import threading
import time
from pathlib import Path

from colloc_balance.cli.commands import overrides_of
from colloc_balance.cli.parser import build_parser, cli_reference

__all__ = ["main", "build_parser", "cli_reference"]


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
        from colloc_balance.studies.sweep import finished_cases
        from colloc_balance.studies.sweep_file import load_sweep

        try:
            cases = load_sweep(args.sweep, args.intervals, overrides_of(args))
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

