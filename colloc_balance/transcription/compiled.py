"""Per-point functions compiled to machine code (``solver.compile: true``).

CasADi evaluates an SX Function in its virtual machine, one instruction at a time. The NLP's
per-point Jacobians and Hessians (``derivatives``) are the same few functions at every collocation
point, so they are worth compiling: CasADi writes them as C, the system's C compiler builds a shared
library, and the library is kept in a cache keyed by the function itself, so each model is compiled
once per machine (the sagittal model: 13-15 s) and every later solve of any case, mesh or weighting
loads it at once. The compiled code performs the same operations in the same order: the answers are
the same to the last bit (set2_cond4, 100 intervals: the same 65 iterations and objective).

Cache: ``$COLLOC_BALANCE_CACHE`` or ``~/.cache/colloc_balance``, subfolder ``compiled``. Compiler:
``$CC`` or the first of cc, gcc, clang on the PATH. A function above ``MAX_INSTRUCTIONS`` stays
interpreted (the whole 3D model's Hessian, 1.9 M instructions, is 49 MB of C that gcc was still compiling
after 12 minutes). The largest compiled is the 3D symmetric half's Hessian, 1.07 M instructions: 28 MB of C,
10 minutes of gcc -O1 CPU and 6.3 GB of memory once per machine (with its Jacobian, about 12), then 4x faster
evaluations (on fine meshes the factorisation dominates an iteration, so the gain there is small). One library
is built at a time; a compiler that fails leaves that function to CasADi.
"""
from __future__ import annotations

import contextlib
import hashlib
import os
import shutil
import subprocess
import sys
import tempfile
import time
from pathlib import Path

import casadi as ca

#: Functions with more SX instructions than this are left to CasADi's virtual machine (see above).
MAX_INSTRUCTIONS = 1_200_000
#: -O1: most of -O2's speed for a fraction of its compile time on this straight-line code; no fused
#: multiply-adds (GCC contracts a*b+c by default where the processor has them), so that the compiled code
#: rounds exactly as CasADi's virtual machine does.
FLAGS = ("-O1", "-ffp-contract=off", "-shared", "-fPIC")


class CompilerNotFound(RuntimeError):
    """``solver.compile: true`` without a C compiler."""


def cache_dir() -> Path:
    """Where compiled libraries are kept."""
    root = os.environ.get("COLLOC_BALANCE_CACHE") or Path.home() / ".cache" / "colloc_balance"
    return Path(root) / "compiled"


def find_compiler() -> str:
    """The C compiler to use: ``$CC``, else cc, gcc or clang on the PATH."""
    for name in [os.environ.get("CC")] + ["cc", "gcc", "clang"]:
        found = shutil.which(name) if name else None
        if found:
            return found
    raise CompilerNotFound("solver.compile: true needs a C compiler (cc, gcc or clang on the PATH, or $CC); "
                           "install one, or set solver.compile: false")


def _key(f: ca.Function, compiler: str) -> str:
    text = "\n".join([f.serialize(), ca.__version__, compiler, " ".join(FLAGS)])
    return hashlib.sha256(text.encode()).hexdigest()[:20]


def compiled(f: ca.Function, log=None) -> ca.Function:
    """``f`` as a compiled library (built on first use, then loaded from the cache), or ``f`` itself when it
    is too large to compile (see ``MAX_INSTRUCTIONS``). The returned Function has no derivatives: use it
    where values are evaluated, never where CasADi must differentiate."""
    say = log or (lambda msg: print(msg, file=sys.stderr, flush=True))
    n = f.n_instructions()
    if n > MAX_INSTRUCTIONS:
        say(f"{f.name()}: {n:,} instructions, above the {MAX_INSTRUCTIONS:,} compiled; evaluated by CasADi")
        return f
    compiler = find_compiler()
    name = f"{f.name()}_{_key(f, compiler)}"
    lib = cache_dir() / f"{name}.so"
    if not lib.is_file():
        try:
            lib.parent.mkdir(parents=True, exist_ok=True)
        except OSError as exc:
            raise RuntimeError(f"solver.compile: cannot create the cache folder {lib.parent} ({exc}); point "
                               "COLLOC_BALANCE_CACHE at a writable folder, or set solver.compile: false") from exc
        # one build at a time in the cache (the 3D half's Hessian needs 6.3 GB); parallel sweep workers that meet
        # a build go on with CasADi's evaluation meanwhile (the same numbers) rather than wait minutes, and load
        # the library when they next build the NLP
        with _exclusive(lib.parent / "build.lock") as held:
            if not held and not lib.is_file():
                say(f"{f.name()}: another process is compiling into {lib.parent}; evaluated by CasADi until the "
                    "next mesh")
                return f
            if not lib.is_file() and not _build(f, n, compiler, lib, say):
                return f
    return ca.external(f.name(), str(lib))


@contextlib.contextmanager
def _exclusive(lock_path: Path):
    """An exclusive lock on ``lock_path`` unless another process holds it: yields False then, else True. Where
    there is no lock to take (no POSIX file locks, a lock file this user cannot open, a file system without
    locks) it yields True without one: at worst two processes compile the same library, and the last one
    replaces it atomically."""
    try:
        import fcntl
    except ImportError:  # pragma: no cover - Windows
        yield True
        return
    try:
        fh = open(lock_path, "a")
    except OSError:
        yield True
        return
    with fh:
        try:
            fcntl.flock(fh, fcntl.LOCK_EX | fcntl.LOCK_NB)
        except BlockingIOError:
            yield False
            return
        except OSError:  # ENOLCK and the like: no locking here
            yield True
            return
        try:
            yield True
        finally:
            fcntl.flock(fh, fcntl.LOCK_UN)


def _build(f: ca.Function, n: int, compiler: str, lib: Path, say) -> bool:
    """Generate ``f``'s C and compile it into ``lib`` (atomically); False, having said why, when the compiler
    fails (the 3D half's Hessian needs 6.3 GB: a compiler killed for memory), so that CasADi evaluates it."""
    name = lib.stem
    say(f"compiling {f.name()} ({n:,} instructions) once for this model, into {lib.parent}")
    t0 = time.perf_counter()
    with tempfile.TemporaryDirectory(dir=lib.parent) as tmp:
        source = Path(tmp) / f"{name}.c"
        gen = ca.CodeGenerator(source.name, {"with_header": False})
        gen.add(f)
        gen.generate(str(tmp) + os.sep)
        built = Path(tmp) / lib.name
        run = subprocess.run([compiler, *FLAGS, str(source), "-o", str(built)], capture_output=True, text=True)
        if run.returncode != 0:
            how = f"killed by signal {-run.returncode}" if run.returncode < 0 else f"exit status {run.returncode}"
            say(f"compiling {f.name()} with {compiler} failed ({how}; out of memory?):\n{run.stderr[-2000:]}\n"
                f"{f.name()} is evaluated by CasADi instead (the same numbers, slower)")
            return False
        os.replace(built, lib)  # atomic: a reader never sees half a library
    say(f"compiled {f.name()} in {time.perf_counter() - t0:.0f} s")
    return True
