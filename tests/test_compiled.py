"""Compiled per-point functions (``solver.compile``): the compiled code gives the interpreted values,
the library is built once and then loaded from the cache, too large a function stays interpreted, and the
problem-file key reaches the NLP's derivatives. The model's own functions are not compiled here (the
sagittal model takes ~40 s); benchmarks/compiled_points.py measures them and their solves."""
from __future__ import annotations

import shutil
from dataclasses import replace
from pathlib import Path

import casadi as ca
import numpy as np
import pytest

from colloc_balance.transcription import compiled as comp
from colloc_balance.transcription.derivatives import structured_derivatives

PROBLEMS = Path(__file__).resolve().parent.parent / "problems"
needs_cc = pytest.mark.skipif(not any(shutil.which(c) for c in ("cc", "gcc", "clang")),
                              reason="no C compiler on this machine (cc, gcc or clang)")


@pytest.fixture
def cache(tmp_path, monkeypatch):
    monkeypatch.setenv("COLLOC_BALANCE_CACHE", str(tmp_path / "cache"))
    return tmp_path / "cache" / "compiled"


def _toy_point():
    """A point function (z, plat) -> P with products, trigonometry and a division, like the model's."""
    z, pl = ca.SX.sym("z", 3), ca.SX.sym("pl", 1)
    out = ca.vertcat(ca.sin(z[0]) * z[1] + pl, z[2] ** 3 / (1 + z[0] ** 2), ca.cos(z[1] * z[2]) * pl)
    return ca.Function("toy_point", [z, pl], [out])


@needs_cc
def test_compiled_function_equals_the_interpreted_one_and_is_built_once(cache):
    f = _toy_point()
    z, pl = f.sx_in()
    (p,) = f.call([z, pl])
    fj = ca.Function("toy_val_jac", [z, pl], [p, ca.jacobian(p, z)])
    messages: list[str] = []
    g = comp.compiled(fj, log=messages.append)
    assert any(m.startswith("compiling toy_val_jac") for m in messages)
    assert len(list(cache.glob("toy_val_jac_*.so"))) == 1
    zs = np.random.default_rng(0).standard_normal((3, 7))
    ps = np.linspace(-1.0, 1.0, 7)[None, :]
    for a, b in zip(g.map(7)(zs, ps), fj.map(7)(zs, ps)):
        assert a.sparsity() == b.sparsity()
        np.testing.assert_array_equal(np.array(a), np.array(b))  # the same operations in the same order
    messages.clear()
    comp.compiled(fj, log=messages.append)  # the second time: loaded from the cache, nothing compiled
    assert messages == []


def test_too_large_a_function_stays_interpreted(cache, monkeypatch):
    monkeypatch.setattr(comp, "MAX_INSTRUCTIONS", 3)
    messages: list[str] = []
    f = _toy_point()
    assert comp.compiled(f, log=messages.append) is f
    assert "evaluated by CasADi" in messages[0] and not cache.exists()


def test_no_compiler_is_a_clear_error(monkeypatch):
    monkeypatch.setattr(comp.shutil, "which", lambda name: None)
    with pytest.raises(comp.CompilerNotFound, match="solver.compile: false"):
        comp.find_compiler()


@needs_cc
def test_structured_derivatives_compiled_equal_interpreted(cache):
    """The NLP's gradient, Jacobian and Hessian through compiled per-point functions: the same values."""
    point = _toy_point()
    n_pts = 4
    w = ca.MX.sym("w", 3 * n_pts)
    par = ca.MX.sym("p", 1)
    Z = ca.reshape(w, 3, n_pts)
    P = ca.MX.sym("P", 3, n_pts)
    glue = ca.Function("glue", [w, P, par], [par * ca.sumsqr(P[0, :]) + ca.sum2(P[1, :] * P[2, :]),
                                             ca.vec(P[1:, :]) - 0.1 * w[:2 * n_pts]])
    plat = np.linspace(0.0, 0.3, n_pts)[None, :]
    ref = structured_derivatives(point, n_pts, plat, w, par, Z, glue)
    fast = structured_derivatives(point, n_pts, plat, w, par, Z, glue, compile_points=True)
    x = np.random.default_rng(1).standard_normal(3 * n_pts)
    lam = np.random.default_rng(2).standard_normal(2 * n_pts)
    for name, args in (("grad_f", (x, 2.0)), ("jac_g", (x, 2.0)), ("hess_lag", (x, 2.0, 0.7, lam))):
        got, want = getattr(fast, name)(*args), getattr(ref, name)(*args)
        for a, b in zip(*(r if isinstance(r, tuple) else (r,) for r in (got, want))):
            np.testing.assert_array_equal(np.array(a), np.array(b), err_msg=name)
    f_ref = float(ca.Function("f", [w, par], [ref.f])(x, 2.0))
    assert float(ca.Function("f", [w, par], [fast.f])(x, 2.0)) == f_ref
    ca.Function("df", [w, par], [ca.gradient(fast.f, w)])  # f stays differentiable (nlpsol needs it)


def test_problem_key_reaches_the_derivatives(monkeypatch):
    """``solver.compile: true`` hands the three per-point derivative functions to the compiler (recorded
    here, not compiled), and a non-boolean value is an error naming the key."""
    from colloc_balance.problem.problem_file import load_problem
    from colloc_balance.problem.sections import Mesh, ProblemFileError
    from colloc_balance.transcription import derivatives
    from colloc_balance.transcription.ocp import build_ocp

    seen: list[str] = []
    monkeypatch.setattr(derivatives, "compiled", lambda f: seen.append(f.name()) or f)
    p = load_problem(PROBLEMS / "set1_trunk.yaml", {"mesh.convergence.enabled": False, "solver.compile": True})
    assert p.solver.compile is True
    build_ocp(replace(p, mesh=Mesh(4, "hermite-simpson")))
    assert sorted(seen) == ["point_hess", "point_rows", "point_val_jac"]
    with pytest.raises(ProblemFileError, match="solver.compile"):
        load_problem(PROBLEMS / "set1_trunk.yaml", {"solver.compile": "yes"})


def test_an_unwritable_cache_is_a_clear_error(tmp_path, monkeypatch):
    blocker = tmp_path / "file"
    blocker.write_text("not a folder")
    monkeypatch.setenv("COLLOC_BALANCE_CACHE", str(blocker))
    monkeypatch.setattr(comp, "find_compiler", lambda: "cc")
    with pytest.raises(RuntimeError, match="COLLOC_BALANCE_CACHE"):
        comp.compiled(_toy_point(), log=lambda m: None)


@needs_cc
def test_two_processes_compile_a_library_once(cache):
    """Parallel sweep workers meeting the same function: one compiles it; the other, if it comes while that runs,
    evaluates it with CasADi meanwhile (and says so), else loads the library. Both give the same value."""
    import subprocess
    import sys

    script = ("import casadi as ca, sys\n"
              "sys.path.insert(0, sys.argv[1])\n"
              "from test_compiled import _toy_point\n"
              "from colloc_balance.transcription.compiled import compiled\n"
              "g = compiled(_toy_point(), log=print)\n"
              "print('value', float(g(ca.DM([0.1, 0.2, 0.3]), 0.5)[0]))\n")
    procs = [subprocess.Popen([sys.executable, "-c", script, str(Path(__file__).parent)], stdout=subprocess.PIPE,
                              text=True) for _ in range(2)]
    outs = [p.communicate(timeout=120)[0] for p in procs]
    assert all(p.returncode == 0 for p in procs), outs
    assert sum(o.count("compiling toy_point") for o in outs) == 1, outs
    assert len({o.splitlines()[-1] for o in outs}) == 1  # the same value from both
    later = subprocess.run([sys.executable, "-c", script, str(Path(__file__).parent)], capture_output=True,
                           text=True, timeout=120)
    assert "compiling" not in later.stdout and "being compiled" not in later.stdout  # built once, then loaded


@needs_cc
def test_a_function_another_process_is_compiling_is_evaluated_meanwhile(cache):
    fcntl = pytest.importorskip("fcntl")
    f = _toy_point()
    lib = comp.cache_dir() / f"{f.name()}_{comp._key(f, comp.find_compiler())}.so"
    lib.parent.mkdir(parents=True, exist_ok=True)
    with open(comp.cache_dir() / "build.lock", "a") as fh:  # another open file: flock treats it as another process's
        fcntl.flock(fh, fcntl.LOCK_EX)
        said = []
        assert comp.compiled(f, log=said.append) is f
        assert len(said) == 1 and "another process is compiling" in said[0] and not lib.exists()
    assert comp.compiled(f, log=said.append) is not f and lib.is_file()  # the lock free: built and loaded


@needs_cc
def test_a_compiler_that_fails_leaves_the_function_to_casadi(cache, tmp_path, monkeypatch):
    failing = tmp_path / "cc"
    failing.write_text("#!/bin/sh\necho 'cc1: out of memory' >&2\nexit 1\n")
    failing.chmod(0o755)
    monkeypatch.setenv("CC", str(failing))
    f = _toy_point()
    said = []
    assert comp.compiled(f, log=said.append) is f
    assert "failed (exit status 1; out of memory?)" in said[-1] and "cc1: out of memory" in said[-1]


@needs_cc
@pytest.mark.slow(seconds=25)
def test_the_sagittal_models_derivatives_compiled_equal_interpreted(cache):
    """The shipped model's own per-point functions (muscle curves, path polynomials, the multibody terms), compiled
    into an empty cache (~15 s): the NLP's gradient, Jacobian and Hessian at a random point, exactly equal."""
    from colloc_balance.problem.problem_file import load_problem
    from colloc_balance.problem.sections import Mesh
    from colloc_balance.transcription.ocp import build_ocp

    p = load_problem(PROBLEMS / "set1_trunk.yaml", {"mesh.convergence.enabled": False})
    p = replace(p, mesh=Mesh(4, "hermite-simpson"))
    ref = build_ocp(p)
    fast = build_ocp(load_problem(PROBLEMS / "set1_trunk.yaml", {"mesh.convergence.enabled": False, "solver.compile": True})
                     .with_nodes(ref.nodes))
    assert len(list(cache.glob("*.so"))) == 3
    rng = np.random.default_rng(3)
    w = ref.w0 + 0.05 * rng.standard_normal(ref.w0.shape)
    lam = rng.standard_normal(len(ref.lbg))
    par = ref.parameters()
    for name, args in (("grad_f", (w, par)), ("jac_g", (w, par)), ("hess_lag", (w, par, 0.7, lam))):
        got, want = getattr(fast.derivatives, name)(*args), getattr(ref.derivatives, name)(*args)
        for a, b in zip(*(r if isinstance(r, tuple) else (r,) for r in (got, want))):
            assert a.sparsity() == b.sparsity(), name
            np.testing.assert_array_equal(np.array(a.nonzeros()), np.array(b.nonzeros()), err_msg=name)
