"""Writes the corpus of bad inputs next to this file (run once; the files are committed).

    python tests/bad_inputs/make_corpus.py

Every file is a problem, sweep, model or trace file with one thing wrong; ``corpus.yaml`` lists
each with the CLI command that reads it and the key its error must name. ``test_bad_inputs.py``
runs them all.
"""
from __future__ import annotations

from pathlib import Path

import yaml

HERE = Path(__file__).resolve().parent
ROOT = HERE.parent.parent
BASE = "extends: ../../problems/base.yaml\ncase: bad\n"
MODEL_LINES = (ROOT / "models" / "gait2392_sagittal.yaml").read_text().splitlines(keepends=True)
#: the shipped model with its first muscle only: small, valid (``valid_small_model.yaml``)
SMALL_MODEL = "".join(MODEL_LINES[:MODEL_LINES.index("- name: glut_med2\n")])

PROBLEMS = {  # file: (text, key)
    "p_intervals_type.yaml": (BASE + "mesh: {intervals: fifty}\n", "mesh.intervals"),
    "p_intervals_huge.yaml": (BASE + "mesh: {intervals: 100000000}\n", "mesh.intervals"),
    "p_intervals_float.yaml": (BASE + "mesh: {intervals: 50.5}\n", "mesh.intervals"),
    "p_scheme.yaml": (BASE + "mesh: {scheme: euler}\n", "mesh.scheme"),
    "p_convergence_switch.yaml": (BASE + "mesh: {convergence: false}\n", "mesh.convergence"),
    "p_weight_negative.yaml": (BASE + "weights: {k_x: 20, k_theta: -5, k_mu: 0.005}\n", "weights.k_theta"),
    "p_weight_bool.yaml": (BASE + "weights: {k_x: true, k_theta: 0, k_mu: 0.005}\n", "weights.k_x"),
    "p_weight_missing.yaml": ("format: colloc_balance.problem/1\ncase: bad\nmodel: ../../models/gait2392_sagittal.yaml\n",
                              "weights.k_x"),
    "p_unknown_key.yaml": (BASE + "colour: blue\n", "colour"),
    "p_unknown_nested.yaml": (BASE + "mesh: {intervalz: 50}\n", "mesh.intervalz"),
    "p_effort_scale_nan.yaml": (BASE + "effort_scale: .nan\n", "effort_scale"),
    "p_effort_scale_zero.yaml": (BASE + "effort_scale: 0\n", "effort_scale"),
    "p_window_inf.yaml": (BASE + "window_s: [0.0, .inf]\n", "window_s"),
    "p_window_reversed.yaml": (BASE + "window_s: [1.5, 0.0]\n", "window_s"),
    "p_window_text.yaml": (BASE + "window_s: from 0 to 1.5\n", "window_s"),
    "p_terminal_window_outside.yaml": (BASE + "terminal_window_s: [1.6, 1.7]\n", "terminal_window_s"),
    "p_delay_too_long.yaml": (BASE + "delay: {duration_s: 1.49}\n", "delay.duration_s"),
    "p_delay_negative.yaml": (BASE + "delay: {duration_s: -0.1}\n", "delay.duration_s"),
    "p_joint_bounds_reversed.yaml": (BASE + "bounds: {joints_deg: {knee_flexion: [90.0, 0.0]}}\n",
                                     "bounds.joints_deg.knee_flexion"),
    "p_joint_bounds_unknown.yaml": (BASE + "bounds: {joints_deg: {elbow_flexion: [0.0, 90.0]}}\n",
                                    "bounds.joints_deg.elbow_flexion"),
    "p_activation_bounds.yaml": (BASE + "bounds: {activation: [0.0, 1.0]}\n", "bounds.activation"),
    "p_format.yaml": (BASE + "format: colloc_balance.problem/2\n", "format"),
    "p_case_slash.yaml": ("extends: ../../problems/base.yaml\ncase: a/b\n", "case"),
    "p_model_missing.yaml": (BASE + "model: nowhere.yaml\n", "model"),
    "p_extends_missing.yaml": ("extends: nowhere.yaml\ncase: bad\n", "extends"),
    "p_extends_cycle_a.yaml": ("extends: p_extends_cycle_b.yaml\ncase: bad\n", "extends"),
    "p_extends_cycle_b.yaml": ("extends: p_extends_cycle_a.yaml\ncase: bad\n", "extends"),
    "p_truncated.yaml": (BASE + "weights: {k_x: 20, k_theta: 0,\n", "<yaml>"),
    "p_top_level_list.yaml": ("- extends: ../../problems/base.yaml\n", "<top level>"),
    "p_empty.yaml": ("", "format"),
    "p_solver_ipopt.yaml": (BASE + "solver: {ipopt: max_iter=5}\n", "solver.ipopt"),
    "p_linear_solver.yaml": (BASE + "solver: {linear_solver: pardiso}\n", "solver.linear_solver"),
    "p_perturbation_impossible.yaml": (BASE + "perturbation: {displacement_cm: 1.0}\n", "perturbation"),
    "p_perturbation_type.yaml": (BASE + "perturbation: {type: sine}\n", "perturbation.type"),
    "p_support_negative.yaml": (BASE + "support: {friction_coefficient: -0.6}\n", "support.friction_coefficient"),
    "p_effort_measure.yaml": (BASE + "effort: {measure: activation_quartic}\n", "effort.measure"),
    "p_acceptance_zero.yaml": (BASE + "acceptance: {joint_speed_deg_s: 0}\n", "acceptance.joint_speed_deg_s"),
    "p_model_bad.yaml": (BASE + "model: m_mass_negative.yaml\n", "bodies[0].mass_kg"),
    "p_trace_missing.yaml": (BASE + "perturbation: {type: trace, file: nowhere.csv}\n", "perturbation.file"),
    "p_trace_header.yaml": (BASE + "perturbation: {type: trace, file: t_header.csv}\n", "perturbation.file"),
    "p_trace_text.yaml": (BASE + "perturbation: {type: trace, file: t_text.csv}\n", "perturbation.file"),
    "p_trace_nan.yaml": (BASE + "perturbation: {type: trace, file: t_nan.csv}\n", "perturbation.file"),
    "p_trace_backwards.yaml": (BASE + "perturbation: {type: trace, file: t_backwards.csv}\n", "perturbation.file"),
    "p_trace_empty.yaml": (BASE + "perturbation: {type: trace, file: t_empty.csv}\n", "perturbation.file"),
    "p_trace_binary.yaml": (BASE + "perturbation: {type: trace, file: t_binary.csv}\n", "perturbation.file"),
    "p_trace_short.yaml": (BASE + "perturbation: {type: trace, file: t_short.csv}\n", "perturbation.file"),
}
TRACES = {
    "t_header.csv": "t,x\n0,0\n0.1,0\n0.2,0\n0.3,0\n",
    "t_text.csv": "time_s,displacement_m\n0,0\n0.1,abc\n0.2,0\n0.3,0\n",
    "t_nan.csv": "time_s,displacement_m\n0,0\n0.1,nan\n0.2,0\n0.3,0\n",
    "t_backwards.csv": "time_s,displacement_m\n0,0\n0.2,0\n0.1,0\n0.3,0\n",
    "t_empty.csv": "",
    "t_short.csv": "time_s,displacement_m\n0,0\n0.1,0\n",
}
SWEEPS = {
    "s_empty.yaml": ("", "format"),
    "s_format.yaml": ("format: colloc_balance.sweep/0\ncases: []\n", "format"),
    "s_cases_mapping.yaml": ("format: colloc_balance.sweep/1\ncases: {a: 1}\n", "cases"),
    "s_truncated.yaml": ("format: colloc_balance.sweep/1\ncases:\n  - {problem: ../../problems/set1_com.yaml\n",
                         "<yaml>"),
    "s_problem_missing.yaml": ("format: colloc_balance.sweep/1\ncases:\n  - {problem: nowhere.yaml}\n",
                               "cases[0].problem"),
    "s_problem_bad.yaml": ("format: colloc_balance.sweep/1\ncases:\n  - {problem: p_weight_negative.yaml}\n",
                           "weights.k_theta"),
    "s_warm_unknown.yaml": ("format: colloc_balance.sweep/1\ncases:\n"
                            "  - {problem: ../../problems/set1_com.yaml, warm_start: set9}\n", "cases[0].warm_start"),
    "s_warm_cycle.yaml": ("format: colloc_balance.sweep/1\ncases:\n"
                          "  - {problem: ../../problems/set1_com.yaml, warm_start: set1_trunk}\n"
                          "  - {problem: ../../problems/set1_trunk.yaml, warm_start: set1_com}\n", "cases"),
    "s_duplicate.yaml": ("format: colloc_balance.sweep/1\ncases:\n  - {problem: ../../problems/set1_com.yaml}\n"
                         "  - {problem: ../../problems/set1_com.yaml}\n", "cases[1].problem"),
    "s_unknown_key.yaml": ("format: colloc_balance.sweep/1\ncases:\n"
                           "  - {problem: ../../problems/set1_com.yaml, weights: 3}\n", "cases[0].weights"),
}


def _model(old: str, new: str) -> str:
    assert old in SMALL_MODEL, old
    return SMALL_MODEL.replace(old, new, 1)


MODELS = {
    "m_mass_negative.yaml": (_model("  mass_kg: ", "  mass_kg: -"), "bodies[0].mass_kg"),
    "m_inertia_nan.yaml": (_model("  inertia_kg_m2: [", "  inertia_kg_m2: [.nan, "), "bodies[0].inertia_kg_m2"),
    "m_format.yaml": (_model("format: colloc_balance.model/1", "format: colloc_balance.model/9"), "format"),
    "m_root_unknown.yaml": (_model("root: foot", "root: shoe"), "root"),
    "m_muscle_force_text.yaml": (_model("max_isometric_force_N: 1638.0", "max_isometric_force_N: strong"),
                                 "muscles[0].max_isometric_force_N"),
    "m_muscle_coordinate.yaml": (_model("  coordinates:\n  - hip_flexion\n  path:", "  coordinates:\n  - elbow\n  path:"),
                                 "muscles[0].coordinates"),
    "m_path_exponents.yaml": (_model("exponents: [[0], [1], [2]]", "exponents: [[0], [1]]"),
                              "muscles[0].path.exponents"),
    "m_truncated.yaml": (SMALL_MODEL[:SMALL_MODEL.index("gravity_m_s2:")] + "gravity_m_s2: [0.0, -9.8", "<yaml>"),
    "m_empty.yaml": ("", "<top level>"),
    "m_unknown_key.yaml": (SMALL_MODEL + "colour: blue\n", "colour"),
}
BINARY = bytes(range(256)) * 4


def main() -> None:
    corpus = []
    for name, (text, key) in PROBLEMS.items():
        (HERE / name).write_text(text)
        corpus.append({"file": name, "command": "solve", "key": key})
    for name, text in TRACES.items():
        (HERE / name).write_text(text)
    (HERE / "t_binary.csv").write_bytes(BINARY)
    (HERE / "p_binary.yaml").write_bytes(BINARY)
    corpus.append({"file": "p_binary.yaml", "command": "solve", "key": "<file>"})
    for name, (text, key) in SWEEPS.items():
        (HERE / name).write_text(text)
        corpus.append({"file": name, "command": "sweep", "key": key})
    (HERE / "s_binary.yaml").write_bytes(BINARY)
    corpus.append({"file": "s_binary.yaml", "command": "sweep", "key": "<file>"})
    (HERE / "valid_small_model.yaml").write_text(SMALL_MODEL)
    for name, (text, key) in MODELS.items():
        (HERE / name).write_text(text)
        corpus.append({"file": name, "command": "stand", "key": key})
    (HERE / "m_binary.yaml").write_bytes(BINARY)
    corpus.append({"file": "m_binary.yaml", "command": "stand", "key": "<file>"})
    head = "# Bad inputs and the key each error must name (written by make_corpus.py).\n"
    (HERE / "corpus.yaml").write_text(head + yaml.safe_dump({"cases": corpus}, sort_keys=False, width=120))


if __name__ == "__main__":
    main()
