"""The package's import graph, read from the source: one folder per concept, every import points to the
same or an earlier layer, no two modules import each other (directly or round a circle), and the
public API is importable from the top without loading CasADi."""
from __future__ import annotations

import ast
import subprocess
import sys
from pathlib import Path

PKG = Path(__file__).resolve().parents[1] / "colloc_balance"

#: The flow, lowest first; a module may import only from its own layer or the ones before it.
LAYERS = ["version", "reader", "model", "dynamics", "problem", "transcription", "verify", "solver", "output", "studies",
          "opensim", "cli"]


def _module_name(path: Path) -> str:
    parts = list(path.relative_to(PKG.parent).with_suffix("").parts)
    return ".".join(parts[:-1] if parts[-1] == "__init__" else parts)


def _is_module(name: str) -> bool:
    p = PKG.parent / name.replace(".", "/")
    return p.with_suffix(".py").is_file() or (p / "__init__.py").is_file()


def import_graph() -> dict[str, set[str]]:
    """module -> the package modules it imports (at module level or inside functions)."""
    graph = {}
    for path in sorted(PKG.rglob("*.py")):
        mod = _module_name(path)
        deps = set()
        for node in ast.walk(ast.parse(path.read_text())):
            if isinstance(node, ast.ImportFrom):
                assert node.level == 0, f"{mod}: relative import (the package uses absolute imports)"
                base = node.module or ""
                if base.split(".")[0] != "colloc_balance":
                    continue
                for alias in node.names:
                    deps.add(f"{base}.{alias.name}" if _is_module(f"{base}.{alias.name}") else base)
            elif isinstance(node, ast.Import):
                deps.update(a.name for a in node.names if a.name.split(".")[0] == "colloc_balance")
        graph[mod] = deps - {mod}
    return graph


def layer(mod: str) -> int:
    parts = mod.split(".")
    assert len(parts) >= 2, mod
    return LAYERS.index(parts[1])


def test_every_module_belongs_to_a_layer_folder():
    graph = import_graph()
    tops = {m.split(".")[1] for m in graph if m != "colloc_balance"}
    assert tops == set(LAYERS), f"folders/modules at the top not in the layer list: {tops ^ set(LAYERS)}"
    for folder in LAYERS:
        init = PKG / folder / "__init__.py"
        if (PKG / folder).is_dir():
            doc = ast.get_docstring(ast.parse(init.read_text()))
            assert doc and len(doc) > 80, f"{init}: each folder says in a paragraph what it holds"


def upward_imports(graph: dict[str, set[str]]) -> list[tuple[str, str]]:
    return [(m, d) for m, deps in graph.items() if m != "colloc_balance"
            for d in deps if d != "colloc_balance" and layer(d) > layer(m)]


def test_no_import_from_a_lower_layer_to_a_higher_one():
    bad = upward_imports(import_graph())
    assert not bad, "imports against the flow: " + ", ".join(f"{m} -> {d}" for m, d in bad)


def test_only_the_top_imports_the_top():
    bad = [m for m, deps in import_graph().items() if "colloc_balance" in deps]
    assert not bad, f"modules importing the package's public API (import from the defining module): {bad}"


def test_no_circle_of_imports():
    graph = import_graph()
    state: dict[str, int] = {}
    path: list[str] = []

    def visit(m: str) -> None:
        state[m] = 1
        path.append(m)
        for d in sorted(graph.get(m, ())):
            if state.get(d) == 1:
                raise AssertionError("circle of imports: " + " -> ".join(path[path.index(d):] + [d]))
            if d not in state:
                visit(d)
        path.pop()
        state[m] = 2

    for m in sorted(graph):
        if m not in state:
            visit(m)


def test_the_graph_reader_sees_imports_and_violations():
    """The reader itself (so the tests above cannot pass vacuously): it sees module-level and
    in-function imports, and an upward import in a graph is caught."""
    graph = import_graph()
    assert len(graph) > 40
    assert "colloc_balance.transcription.ocp" in graph["colloc_balance.solver.ipopt"]  # module level
    assert "colloc_balance.verify.simulate" in graph["colloc_balance.solver.refinement_rules"]  # in a function
    assert upward_imports({"colloc_balance.dynamics.muscle": {"colloc_balance.studies.sweep"}})


def _top_level_names(module: str) -> set[str]:
    p = PKG.parent / module.replace(".", "/")
    path = p / "__init__.py" if (p / "__init__.py").is_file() else p.with_suffix(".py")
    names = set()
    for node in ast.parse(path.read_text()).body:
        if isinstance(node, (ast.FunctionDef, ast.AsyncFunctionDef, ast.ClassDef)):
            names.add(node.name)
        elif isinstance(node, (ast.Assign, ast.AnnAssign)):
            for t in (node.targets if isinstance(node, ast.Assign) else [node.target]):
                names.update(n.id for n in ast.walk(t) if isinstance(n, ast.Name))
        elif isinstance(node, (ast.Import, ast.ImportFrom)):
            names.update((a.asname or a.name).split(".")[0] for a in node.names)
        elif isinstance(node, (ast.If, ast.Try)):
            for sub in ast.walk(node):
                if isinstance(sub, (ast.FunctionDef, ast.ClassDef)):
                    names.add(sub.name)
                elif isinstance(sub, (ast.Import, ast.ImportFrom)):
                    names.update((a.asname or a.name).split(".")[0] for a in sub.names)
    if module == "colloc_balance":
        names.update(ast.literal_eval(next(n.value for n in ast.parse(path.read_text()).body
                                           if isinstance(n, ast.AnnAssign | ast.Assign) and "_API" in ast.dump(n))))
    return names


def test_every_imported_name_exists():
    """Every ``from colloc_balance.X import name`` (code, tests, benchmarks; also inside functions) names a
    module or a top-level name of X: a stale import after a move fails here, not when a user reaches it."""
    root = PKG.parent
    missing = []
    for path in [*PKG.rglob("*.py"), *(root / "tests").rglob("*.py"), *(root / "benchmarks").rglob("*.py")]:
        for node in ast.walk(ast.parse(path.read_text())):
            if isinstance(node, ast.ImportFrom) and node.level == 0 and (node.module or "").split(".")[0] == "colloc_balance":
                if not _is_module(node.module):
                    missing.append(f"{path.relative_to(root)}: no module {node.module}")
                    continue
                defined = _top_level_names(node.module)
                missing += [f"{path.relative_to(root)}: {node.module} has no {a.name}" for a in node.names
                            if a.name not in defined and not _is_module(f"{node.module}.{a.name}")]
    assert not missing, "\n".join(missing)


def test_public_api_from_the_top_without_casadi():
    code = ("import sys, colloc_balance as cb; assert 'casadi' not in sys.modules; "
            "names = [n for n in cb.__all__ if n != '__version__']; "
            "[getattr(cb, n) for n in names]; assert 'casadi' in sys.modules; print(len(names))")
    out = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, timeout=120)
    assert out.returncode == 0, out.stderr
    assert int(out.stdout) >= 12
