"""Problem files: the shipped cases load; malformed files name file, key, found and expected."""
from __future__ import annotations

from pathlib import Path

import pytest
import yaml

from colloc_balance.problem.problem_file import load_problem
from colloc_balance.problem.sections import ProblemFileError

PROBLEMS = Path(__file__).resolve().parent.parent / "problems"
CASES = (["set1_com", "set1_trunk"] + [f"set2_cond{i}" for i in range(1, 8)]
         + [f"set3_{lvl}_cond{i}" for lvl in ("low", "high") for i in range(1, 8)])


def test_all_23_cases_load_with_spec_weights():
    ks = [10, 50, 100, 200, 300, 400, 500]
    assert len(CASES) == 23
    for name in CASES:
        p = load_problem(PROBLEMS / f"{name}.yaml")
        assert p.case == name
        assert p.terminal_weights == {"k_xf": 1e4, "k_vf": 1e5, "k_af": 1.0, "k_thetaf": 2e4, "k_omegaf": 1e8}
        if name.startswith("set2") or name.startswith("set3"):
            i = int(name[-1])
            assert p.weights["k_theta"] == ks[i - 1] and p.weights["k_x"] == 20
            assert p.weights["k_mu"] == {"set2": 0.005, "set3_low": 0.0005, "set3_high": 0.05}[name.rsplit("_", 1)[0]]
    assert load_problem(PROBLEMS / "set1_trunk.yaml").weights == {"k_x": 0.0, "k_theta": 500.0, "k_mu": 0.005}


def test_sweep_file_lists_every_case():
    doc = yaml.safe_load((PROBLEMS / "table2.yaml").read_text())
    names = [c["problem"][:-5] for c in doc["cases"]]
    assert sorted(names) == sorted(CASES)


def _write(tmp_path, text):
    (tmp_path / "base.yaml").write_text((PROBLEMS / "base.yaml").read_text().replace(
        "../models/", str(PROBLEMS.parent / "models") + "/"))
    f = tmp_path / "case.yaml"
    f.write_text("extends: base.yaml\ncase: c\n" + text)
    return f


@pytest.mark.parametrize("text,key,expected", [
    ("mesh: {intervals: 2}\n", "mesh.intervals", ">= 3"),
    ("mesh: {scheme: euler}\n", "mesh.scheme", "hermite-simpson"),
    ("weights: {k_x: -1, k_theta: 0, k_mu: 0.005}\n", "weights.k_x", ">= 0"),
    ("weights: {k_x: 1, k_theta: 0, k_mu: 0.005, k_z: 1}\n", "weights.k_z", "only the keys"),
    ("excitation: {parameterisation: fourier}\n", "excitation.parameterisation", "spline"),
    ("delay: {excitation: zero}\n", "delay.excitation", "quiet_standing"),
    ("perturbation: {peak_velocity_cm_s: abc}\n", "perturbation.peak_velocity_cm_s", "finite number"),
    ("perturbation: {type: trace, file: missing.csv}\n", "perturbation.file", "no such trace file"),
    ("bounds: {activation: [0, 1]}\n", "bounds.activation", "0 < lower"),
    ("solver: {linear_solver: pardiso}\n", "solver.linear_solver", "mumps"),
    ("model: nowhere.yaml\n", "model", "existing model"),
    ("terminal_window_s: [1.6, 1.7]\n", "terminal_window_s", "inside window_s"),
    ("colour: blue\n", "colour", "only the keys"),
    ("acceptance: {joint_speed_deg_s: 0}\n", "acceptance.joint_speed_deg_s", "> 0"),
    ("acceptance: {max_feedback_correction: .nan}\n", "acceptance.max_feedback_correction", "finite number"),
    ("acceptance: {speed: 1}\n", "acceptance.speed", "only the keys"),
    ("support: {friction_coefficient: -0.6}\n", "support.friction_coefficient", "> 0"),
    ("support: {vertical_force_band_N: [200]}\n", "support.vertical_force_band_N", "finite number"),
    ("support: {band: 200}\n", "support.band", "only the keys"),
    ("effort: {measure: activation_quartic}\n", "effort.measure", "activation_cubed"),
    ("mesh: {refine: {from_s: 0.1}}\n", "mesh.refine", "a list"),
    ("mesh: {refine: [{from_s: 0.5, to_s: 0.1, factor: 2}]}\n", "mesh.refine[0].to_s", "after from_s"),
    ("mesh: {refine: [{from_s: 0.1, to_s: 0.5, factor: 0.5}]}\n", "mesh.refine[0].factor", ">= 1.0"),
    ("mesh: {refine: [{from_s: 0.1, to_s: 0.5}]}\n", "mesh.refine[0].factor", "present"),
    ("end_constraints: 1.5\n", "end_constraints", "<= 1.0"),
    ("end_constraints: 0\n", "end_constraints", "> 0.0"),
    ("end_constraints: true\n", "end_constraints", "finite number"),
])
def test_malformed_problem_files(tmp_path, text, key, expected):
    f = _write(tmp_path, text)
    with pytest.raises(ProblemFileError) as exc:
        load_problem(f)
    msg = str(exc.value)
    assert str(f) in msg and f"'{key}'" in msg and expected in msg, msg


def test_missing_extends_names_the_file(tmp_path):
    f = tmp_path / "c.yaml"
    f.write_text("extends: nothere.yaml\n")
    with pytest.raises(ProblemFileError, match="extends"):
        load_problem(f)


def test_extends_list_reads_the_files_in_order_then_this_one(tmp_path):
    f = _write(tmp_path, "")
    (tmp_path / "weights.yaml").write_text("weights: {k_x: 7.0, k_theta: 3.0, k_mu: 0.005}\nmesh: {intervals: 11}\n")
    (tmp_path / "design.yaml").write_text("mesh: {intervals: 13}\neffort_scale: 5.0\n")
    f.write_text("extends: [base.yaml, weights.yaml, design.yaml]\ncase: c\neffort_scale: 6.0\n")
    p = load_problem(f)
    assert (p.weights["k_x"], p.weights["k_theta"]) == (7.0, 3.0)  # from the second file
    assert p.mesh.intervals == 13  # the third overrides the second
    assert p.effort_scale == 6.0  # the file's own keys override all of them
    f.write_text("extends: [base.yaml, nothere.yaml]\ncase: c\n")
    with pytest.raises(ProblemFileError, match="nothere"):
        load_problem(f)
    f.write_text("extends: [base.yaml, 3]\ncase: c\n")
    with pytest.raises(ProblemFileError, match="list of them"):
        load_problem(f)


def test_an_error_shows_a_long_path_whole_and_cuts_a_long_value_in_its_middle(tmp_path):
    deep = tmp_path.joinpath(*["a_rather_long_folder_name"] * 6)
    deep.mkdir(parents=True)
    f = _write(deep, "extends: [base.yaml, missing_weights.yaml]\n")
    f.write_text("extends: [base.yaml, missing_weights.yaml]\ncase: c\n")
    with pytest.raises(ProblemFileError, match="missing_weights.yaml'") as e:
        load_problem(f)
    assert str(deep / "missing_weights.yaml") in str(e.value)
    long_list = list(range(200))
    f.write_text(f"extends: base.yaml\ncase: c\nweights: {long_list}\n")
    with pytest.raises(ProblemFileError) as e:
        load_problem(f)
    msg = str(e.value)
    assert " ... " in msg and "199]" in msg and len(msg) < len(str(f)) + 400  # the end of the list shows, not all of it
    f.write_text(f"extends: base.yaml\ncase: c\neffort_scale: {'x' * 5000}end\n")
    with pytest.raises(ProblemFileError) as e:  # a long text is cut too, its end kept
        load_problem(f)
    assert "xend'" in str(e.value) and len(str(e.value)) < len(str(f)) + 1400


def test_config_hash_changes_with_content():
    a = load_problem(PROBLEMS / "set2_cond1.yaml")
    b = load_problem(PROBLEMS / "set2_cond2.yaml")
    assert a.config_hash() != b.config_hash()
    assert a.config_hash() == load_problem(PROBLEMS / "set2_cond1.yaml").config_hash()
    assert a.same_nlp_as(b) and not a.same_nlp_as(a.with_intervals(20))


def test_mesh_override_changes_the_hash():
    a = load_problem(PROBLEMS / "set1_com.yaml")
    b = a.with_intervals(20)
    assert b.mesh.intervals == 20 and b.config_hash() != a.config_hash()
    assert a.with_intervals(a.mesh.intervals).config_hash() == a.config_hash()


def test_verdict_and_support_keys(tmp_path):
    """The acceptance limits default to formulation section 8, the support constraints to off."""
    p = load_problem(PROBLEMS / "set1_com.yaml")
    assert p.acceptance == {"com_cm": 0.5, "com_vel_cm_s": 1.0, "trunk_deg": 1.0, "joint_speed_deg_s": 2.0,
                            "max_joint_gap_deg": 1.0, "max_feedback_correction": 0.05}
    assert p.support.vertical_force_band_N is None and p.support.friction_coefficient is None
    assert p.effort_measure == "activation_squared"
    q = load_problem(_write(tmp_path, "support: {vertical_force_band_N: 200, friction_coefficient: 0.6}\n"
                                      "effort: {measure: activation_cubed}\nacceptance: {joint_speed_deg_s: 5}\n"))
    assert q.support.vertical_force_band_N == 200.0 and q.support.friction_coefficient == 0.6
    assert q.effort_measure == "activation_cubed" and q.acceptance["joint_speed_deg_s"] == 5.0
    assert p.effort_scale == 2700.0 and q.effort_scale == 5040.0  # each measure's calibrated default
    r = load_problem(_write(tmp_path, "effort: {measure: activation_cubed}\neffort_scale: 1.0e4\n"))
    assert r.effort_scale == 1e4 and r.config_hash() != q.config_hash()
    assert q.config_hash() != p.config_hash()


def test_mesh_refinement_concentrates_the_intervals(tmp_path):
    """mesh.refine: the region gets `factor` times shorter intervals, its edges become nodes, the
    interval count is kept, and the hash follows."""
    import numpy as np

    from colloc_balance.transcription.mesh import collocation_mesh
    from colloc_balance.transcription.schemes import SCHEMES

    plain = load_problem(PROBLEMS / "set1_com.yaml")
    p = load_problem(_write(tmp_path, "mesh: {refine: [{from_s: 0.1, to_s: 0.5, factor: 3}]}\n"))
    assert p.mesh.refine == ((0.1, 0.5, 3.0),) and p.config_hash() != plain.config_hash()
    nodes = collocation_mesh(p, SCHEMES["hermite-simpson"]).nodes
    h = np.diff(nodes)
    assert len(h) == 50 and np.isclose(nodes, 0.5).any()
    inside, outside = h[(nodes[:-1] >= 0.1 - 1e-12) & (nodes[1:] <= 0.5 + 1e-12)], h[nodes[:-1] >= 0.5 - 1e-12]
    assert np.ptp(inside) < 1e-12 and 2.5 < outside.max() / inside.max() < 3.5
    assert p.with_intervals(80).mesh.refine == p.mesh.refine


def test_raw_ipopt_options_written_1e_minus_4_are_numbers_and_yes_stays_yes(tmp_path):
    """YAML 1.1 reads 1e-4 (no point) as a string and yes / no as booleans; Ipopt would reject either with a type
    error deep in CasADi."""
    p = load_problem(PROBLEMS / "set1_trunk.yaml",
                     {"solver.ipopt.acceptable_tol": "1e-4", "solver.ipopt.acceptable_iter": "10",
                      "solver.ipopt.mu_strategy": "adaptive", "solver.ipopt.print_timing_statistics": True})
    assert p.solver.ipopt == {"acceptable_tol": 1e-4, "acceptable_iter": 10, "mu_strategy": "adaptive",
                              "print_timing_statistics": "yes"}
    from_file = load_problem(_write(tmp_path, "solver: {ipopt: {print_timing_statistics: no}}\n"))
    assert from_file.solver.ipopt == {"print_timing_statistics": "no"}
    assert isinstance(p.solver.ipopt["acceptable_iter"], int)


def test_speed_only_keys_leave_the_hash_alone():
    """A finished case stays finished when a sweep is resumed with compiled evaluation switched on; any key
    that can change the answer still changes the hash."""
    a = load_problem(PROBLEMS / "set1_com.yaml")
    assert load_problem(PROBLEMS / "set1_com.yaml", {"solver.compile": True}).config_hash() == a.config_hash()
    assert load_problem(PROBLEMS / "set1_com.yaml", {"solver.tolerance": 1e-7}).config_hash() != a.config_hash()


def _version_1_hash(problem) -> str:
    """The version-1 hash of the document the problem was read from, with the model file's own text."""
    from colloc_balance.problem import identity

    return identity.legacy_hashes(problem.legacy[0], identity.text_digest(Path(problem.model_file).read_text()))[0]


def test_a_referenced_file_enters_the_hash_by_its_content_not_its_path(tmp_path):
    """A moved clone or results folder keeps its finished cases: the standing law is hashed by its bytes, so a copy
    at another path gives the same hash and a changed file a different one, in version 2 and in version 1."""
    import numpy as np
    f = PROBLEMS / "feedback" / "set1_trunk.yaml"
    a = load_problem(f)
    law = Path(a.control.standing_law)
    copy = tmp_path / "elsewhere" / law.name
    copy.parent.mkdir()
    copy.write_bytes(law.read_bytes())
    assert load_problem(f, {"control.standing_law": str(copy)}).config_hash() == a.config_hash()
    with np.load(law) as z:
        data = {k: z[k] for k in z.files}
    key = next(k for k, v in data.items() if v.dtype.kind == "f")
    data[key] = data[key] * 1.01
    changed = tmp_path / "changed.npz"
    np.savez(changed, **data)
    assert load_problem(f, {"control.standing_law": str(changed)}).config_hash() != a.config_hash()
    # version 1 by content is still recognised; a version-1 hash by the law's path is not offered: it could not tell
    # a changed law at the same path from the one the folder was solved with
    import json

    from colloc_balance.studies.sweep import is_done
    version_1 = _version_1_hash(a)
    assert version_1 in a.known_hashes() and version_1 != a.config_hash()
    assert version_1 == _version_1_hash(load_problem(f, {"control.standing_law": str(copy)}))  # by content
    assert version_1 in load_problem(f, {"control.standing_law": str(copy)}).known_hashes()
    folder = tmp_path / "out" / a.case
    folder.mkdir(parents=True)
    (folder / "solution.npz").write_bytes(b"")
    (folder / "summary.json").write_text(json.dumps({"config_hash": version_1}))
    assert is_done(tmp_path / "out", a)
    assert not is_done(tmp_path / "out", load_problem(f, {"control.standing_law": str(changed)}))


def test_the_hash_is_derived_from_the_typed_problem_so_a_replaced_field_changes_it():
    """Nothing can get out of step: a field changed by dataclasses.replace changes the hash, and the version-1
    hashes of the file it was read from are no longer offered for it."""
    from dataclasses import replace

    a = load_problem(PROBLEMS / "set1_com.yaml")
    b = replace(a, mesh=replace(a.mesh, intervals=20))
    assert b.config_hash() == a.with_intervals(20).config_hash() != a.config_hash()
    assert _version_1_hash(a) in a.known_hashes() and _version_1_hash(a) not in b.known_hashes()
    assert _version_1_hash(a.with_intervals(20)) in a.with_intervals(20).known_hashes()
    assert _version_1_hash(a.with_intervals(20)) not in a.known_hashes()  # the change reached version 1 too
    assert not set(a.known_hashes()) & set(b.known_hashes())


@pytest.mark.parametrize("key,value,extra", [(*kv, None) if len(kv) == 2 else kv for kv in [
    ("mesh.intervals", 40), ("mesh.scheme", "trapezoidal"), ("mesh.convergence.objective_rel_tol", 0.01),
    ("excitation.parameterisation", "mesh"), ("excitation.knots", 12), ("delay.duration_s", 0.12),
    ("delay.excitation", "free_constant"), ("weights.k_x", 21.0), ("terminal_weights.k_xf", 2e4),
    ("terminal_window_s", [1.48, 1.5]), ("window_s", [0.0, 1.6]), ("effort_scale", 2800.0),
    ("effort.measure", "activation_cubed"), ("effort.excitation_weight", 0.01), ("muscle.tendon", "rigid"),
    ("bounds.activation", [0.02, 1.0]), ("bounds.joints_deg", {"knee_flexion": [-5.0, 80.0]}),
    ("solver.tolerance", 1e-7), ("solver.ipopt", {"mu_strategy": "monotone"}), ("solver.hessian", "limited-memory"),
    ("acceptance.com_cm", 0.6), ("support.friction_coefficient", 0.8), ("perturbation.peak_acceleration_g", 0.3),
    ("perturbation.direction", "forward"), ("model_overrides.strength_scale", 0.9),
    ("start_offset_deg", {"ankle_dorsiflexion": 1.0}), ("end_constraints", 0.9), ("case", "other"),
    ("feedback/set3_high_cond7.yaml", "control.max_gain", 20.0),
    ("feedback/set3_high_cond7.yaml", "control.feedback_delay_s", 0.05),
    ("3d/set1_com.yaml", "symmetry", "none"), ("3d/set1_com.yaml", "excitation.legs", "independent"),
]])
def test_every_key_that_can_change_the_answer_changes_the_hash(key, value, extra):
    """(In the parameters a key of set2_cond4 is given with its value; a key of another file as (file, key, value).)"""
    file, key, value = (key, value, extra) if extra is not None else ("set2_cond4.yaml", key, value)
    a = load_problem(PROBLEMS / file)
    assert load_problem(PROBLEMS / file, {key: value}).config_hash() != a.config_hash()


@pytest.mark.parametrize("key,value", [("solver.compile", True), ("solver.print_level", 0),
                                       ("description", "another text")])
def test_keys_that_cannot_change_the_answer_leave_the_hash_alone(key, value):
    a = load_problem(PROBLEMS / "set2_cond4.yaml")
    assert load_problem(PROBLEMS / "set2_cond4.yaml", {key: value}).config_hash() == a.config_hash()


@pytest.mark.parametrize("table,problems", [("table2_converged", ""), ("table2_3d_converged", "3d")])
def test_committed_reference_folders_are_recognised_through_their_earlier_hashes(table, problems):
    """The converged tables are complete, a summary for every case of their sweep file, each written under versions 1
    (sagittal) and 2 (3D), with the model texts the regenerated shipped models replaced; a sweep resumed on them
    skips them."""
    import json

    from colloc_balance.studies.sweep_file import load_sweep

    folders = sorted((PROBLEMS.parent / "results" / "reference" / table).glob("*/summary.json"))
    cases = [c.problem.case for c in load_sweep(PROBLEMS / problems / "table2.yaml")]
    assert sorted(f.parent.name for f in folders) == sorted(cases)
    earlier = 0
    for f in folders:
        summ = json.loads(f.read_text())
        problem = load_problem(PROBLEMS / problems / f"{summ['case']}.yaml")
        assert summ["config_hash"] in problem.known_hashes(), f.parent.name
        earlier += summ["config_hash"] != problem.config_hash()
    assert earlier >= 5  # recognised through an earlier version, not only the current one


def test_every_replaced_model_text_belongs_to_a_shipped_model():
    """A regenerated shipped model names the text it replaced; a model changed in substance must not inherit that
    text's results, so an entry whose model file no longer has that digest is an error to mend here."""
    from colloc_balance.model.digest import REPLACED_MODEL_TEXTS, same_model, text_digest

    shipped = {text_digest(f.read_text()) for f in (PROBLEMS.parent / "models").glob("*.yaml")}
    assert set(REPLACED_MODEL_TEXTS) <= shipped
    new, (old,) = next(iter(REPLACED_MODEL_TEXTS.items()))
    assert same_model(new, old) and not same_model(old, new) and not same_model(new, "0" * 64)


def test_version_2_hashes_name_the_ipopt_options_extra():
    """Folders solved under version 2 are recognised: the same mapping with the raw Ipopt options under ``extra``."""
    from colloc_balance.problem import identity

    p = load_problem(PROBLEMS / "set2_cond4.yaml", {"solver.ipopt": {"mu_strategy": "monotone"}})
    now = identity.canonical(p)
    v2 = identity.as_version_2(now)
    assert now["hash_version"] == 3 and v2["hash_version"] == 2
    assert v2["solver"]["extra"] == now["solver"]["ipopt"] == {"mu_strategy": "monotone"} and "ipopt" not in v2["solver"]
    assert identity.digest(v2) in p.known_hashes()
    # the hashes version 2 wrote for these problems (computed by that version, with the model texts of its day)
    assert "dbc027f0293b01ef" in p.known_hashes()
    assert "4865f9123270e2d6" in load_problem(PROBLEMS / "3d" / "set1_com.yaml",
                                              {"solver.ipopt": {"acceptable_iter": 7}}).known_hashes()


def test_the_canonical_form_refuses_a_type_it_does_not_know():
    from colloc_balance.problem.identity import plain

    with pytest.raises(TypeError, match="no canonical form"):
        plain(object())


def test_the_same_value_written_as_an_integer_or_a_float_gives_the_same_hash():
    a = load_problem(PROBLEMS / "set2_cond4.yaml", {"bounds.activation": [0.01, 1]})
    assert a.config_hash() == load_problem(PROBLEMS / "set2_cond4.yaml").config_hash()
    assert load_problem(PROBLEMS / "set2_cond4.yaml", {"mesh.intervals": 50.0}).config_hash() == a.config_hash()


@pytest.mark.parametrize("folder", ["", "3d"])
def test_only_set3_high_cond1_holds_its_end_as_constraints(folder):
    """The study's cost alone ends within the semi-static limits in 22 of the 23 cases; set3_high_cond1 (the trunk
    at 1.14 deg sagittal, 1.175 deg 3D) holds the end criteria at 0.95 of their limits, and no other case is
    changed."""
    for case in CASES:
        p = load_problem(PROBLEMS / folder / f"{case}.yaml")
        assert p.end_constraint_fraction == (0.95 if case == "set3_high_cond1" else None), case
