"""The generated reference pages are those the code generates now (regenerate them with the command each page
names at its top), and the output reference names every field and file a case writes."""
from __future__ import annotations

from pathlib import Path

from colloc_balance.cli import cli_reference
from colloc_balance.problem.reference import entries, problem_file_reference

DOCS = Path(__file__).resolve().parent.parent / "docs"


def test_cli_reference_is_current():
    assert (DOCS / "reference" / "cli.md").read_text() == cli_reference(), \
        "docs/reference/cli.md is stale: regenerate it with the command at its top"


def test_problem_file_reference_is_current():
    assert (DOCS / "reference" / "problem-file.md").read_text() == problem_file_reference(), \
        "docs/reference/problem-file.md is stale: regenerate it with the command at its top"


def test_problem_file_reference_reads_keys_comments_and_optional_keys():
    text = ("# opening\nformat: x/1\nmesh:\n  intervals: 50   # how many\n                   # (continued)\n"
            "  # a block about the next\n  convergence:\n    enabled: true\n    # refine_by: auto  # optional one\n"
            "# model_overrides:\n#   strength_scale: 0.7  # x force\n")
    header, keys = entries(text)
    assert header == ["opening"]
    got = {e.path: (e.value, e.optional, " ".join(e.comment)) for e in keys}
    assert got["mesh.intervals"] == ("50", False, "how many (continued)")
    assert got["mesh.convergence"] == ("", False, "a block about the next")
    assert got["mesh.convergence.refine_by"] == ("auto", True, "optional one")
    assert got["model_overrides.strength_scale"] == ("0.7", True, "x force")


def documented_in_outputs(names) -> list[str]:
    """The names of ``names`` that docs/reference/outputs.md does not mention as `name`."""
    text = (DOCS / "reference" / "outputs.md").read_text()
    return [n for n in names if f"`{n}`" not in text]


def test_the_shipped_base_file_states_the_code_defaults():
    """problems/base.yaml documents the defaults: a problem of it equals one that gives only the keys without a
    default (format, case, model, weights, the perturbation's type), field for field. The joint bounds are the one
    key whose default lives in the transcription (``DEFAULT_JOINT_BOUNDS_DEG``, used when a problem gives none):
    the file's must equal it."""
    import math

    from colloc_balance.problem.problem_file import problem_from_dict, read_raw
    from colloc_balance.transcription.bounds import DEFAULT_JOINT_BOUNDS_DEG

    base = DOCS.parent / "problems" / "base.yaml"
    doc = read_raw(base)
    full = problem_from_dict(dict(doc, case="x"), base)
    bare = problem_from_dict({"format": doc["format"], "case": "x", "model": doc["model"], "weights": doc["weights"],
                              "perturbation": {"type": doc["perturbation"]["type"]}}, base)
    stated, coded = full.canonical(), bare.canonical()
    assert stated["bounds"].pop("joints_rad") == {k: [math.radians(v) for v in b]
                                                  for k, b in DEFAULT_JOINT_BOUNDS_DEG.items()}
    coded["bounds"].pop("joints_rad")
    assert stated == coded


def _reference_table_module():
    import importlib.util

    path = DOCS.parent / "benchmarks" / "reference_table.py"
    spec = importlib.util.spec_from_file_location("reference_table", path)
    module = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(module)
    return module


def test_readme_3d_table_is_the_committed_reference():
    """The README's 3D table is the one benchmarks/reference_table.py prints from the committed CSV, so its figures
    cannot drift from the reference summaries."""
    table = _reference_table_module()
    rows = table.csv_rows(DOCS.parent / "results" / "reference" / "table2_3d_converged.csv")
    readme = (DOCS.parent / "README.md").read_text()
    start, end = "<!-- 3d table: generated -->\n", "<!-- end of the 3d table -->"
    assert start in readme and end in readme, "README.md has lost the markers around its 3D table"
    quoted = readme.split(start, 1)[1].split(end, 1)[0]
    assert quoted == table.with_beside_markdown(rows, "sagittal"), (
        "README.md's 3D table is stale: replace it with the output of `python benchmarks/reference_table.py "
        "results/reference/table2_3d_converged.csv --with-beside sagittal`")


def test_with_beside_table_cells_carry_the_differences(tmp_path):
    table = _reference_table_module()
    row = {"case": "c", "final_intervals": 100, "objective": 1010.0, "minus_beside_objective_rel": 0.01}
    for k in table.PEAKS:
        row[f"peak_{k}"], row[f"minus_beside_{k}"] = 2.0, -0.25
    row["minus_beside_trunk_deg"] = None
    line = table.with_beside_markdown([row], "other").splitlines()[2]
    assert line.startswith("| c | 100 | 1,010.0 (+1.00 %) | 2.000 (-0.250) | 2.00 |")
    f = tmp_path / "t.csv"
    f.write_text("case,final_intervals,converged,objective,mesh_starts\nc,100,True,1.5,50 default guess 3\n")
    assert table.csv_rows(f) == [{"case": "c", "final_intervals": 100.0, "converged": True, "objective": 1.5,
                                  "mesh_starts": "50 default guess 3"}]
