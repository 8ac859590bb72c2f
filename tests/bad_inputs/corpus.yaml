# Bad inputs and the key each error must name (written by make_corpus.py).
cases:
- file: p_intervals_type.yaml
  command: solve
  key: mesh.intervals
- file: p_intervals_huge.yaml
  command: solve
  key: mesh.intervals
- file: p_intervals_float.yaml
  command: solve
  key: mesh.intervals
- file: p_scheme.yaml
  command: solve
  key: mesh.scheme
- file: p_convergence_switch.yaml
  command: solve
  key: mesh.convergence
- file: p_weight_negative.yaml
  command: solve
  key: weights.k_theta
- file: p_weight_bool.yaml
  command: solve
  key: weights.k_x
- file: p_weight_missing.yaml
  command: solve
  key: weights.k_x
- file: p_unknown_key.yaml
  command: solve
  key: colour
- file: p_unknown_nested.yaml
  command: solve
  key: mesh.intervalz
- file: p_effort_scale_nan.yaml
  command: solve
  key: effort_scale
- file: p_effort_scale_zero.yaml
  command: solve
  key: effort_scale
- file: p_window_inf.yaml
  command: solve
  key: window_s
- file: p_window_reversed.yaml
  command: solve
  key: window_s
- file: p_window_text.yaml
  command: solve
  key: window_s
- file: p_terminal_window_outside.yaml
  command: solve
  key: terminal_window_s
- file: p_delay_too_long.yaml
  command: solve
  key: delay.duration_s
- file: p_delay_negative.yaml
  command: solve
  key: delay.duration_s
- file: p_joint_bounds_reversed.yaml
  command: solve
  key: bounds.joints_deg.knee_flexion
- file: p_joint_bounds_unknown.yaml
  command: solve
  key: bounds.joints_deg.elbow_flexion
- file: p_activation_bounds.yaml
  command: solve
  key: bounds.activation
- file: p_format.yaml
  command: solve
  key: format
- file: p_case_slash.yaml
  command: solve
  key: case
- file: p_model_missing.yaml
  command: solve
  key: model
- file: p_extends_missing.yaml
  command: solve
  key: extends
- file: p_extends_cycle_a.yaml
  command: solve
  key: extends
- file: p_extends_cycle_b.yaml
  command: solve
  key: extends
- file: p_truncated.yaml
  command: solve
  key: <yaml>
- file: p_top_level_list.yaml
  command: solve
  key: <top level>
- file: p_empty.yaml
  command: solve
  key: format
- file: p_solver_ipopt.yaml
  command: solve
  key: solver.ipopt
- file: p_linear_solver.yaml
  command: solve
  key: solver.linear_solver
- file: p_perturbation_impossible.yaml
  command: solve
  key: perturbation
- file: p_perturbation_type.yaml
  command: solve
  key: perturbation.type
- file: p_support_negative.yaml
  command: solve
  key: support.friction_coefficient
- file: p_effort_measure.yaml
  command: solve
  key: effort.measure
- file: p_acceptance_zero.yaml
  command: solve
  key: acceptance.joint_speed_deg_s
- file: p_model_bad.yaml
  command: solve
  key: bodies[0].mass_kg
- file: p_trace_missing.yaml
  command: solve
  key: perturbation.file
- file: p_trace_header.yaml
  command: solve
  key: perturbation.file
- file: p_trace_text.yaml
  command: solve
  key: perturbation.file
- file: p_trace_nan.yaml
  command: solve
  key: perturbation.file
- file: p_trace_backwards.yaml
  command: solve
  key: perturbation.file
- file: p_trace_empty.yaml
  command: solve
  key: perturbation.file
- file: p_trace_binary.yaml
  command: solve
  key: perturbation.file
- file: p_trace_short.yaml
  command: solve
  key: perturbation.file
- file: p_binary.yaml
  command: solve
  key: <file>
- file: s_empty.yaml
  command: sweep
  key: format
- file: s_format.yaml
  command: sweep
  key: format
- file: s_cases_mapping.yaml
  command: sweep
  key: cases
- file: s_truncated.yaml
  command: sweep
  key: <yaml>
- file: s_problem_missing.yaml
  command: sweep
  key: cases[0].problem
- file: s_problem_bad.yaml
  command: sweep
  key: weights.k_theta
- file: s_warm_unknown.yaml
  command: sweep
  key: cases[0].warm_start
- file: s_warm_cycle.yaml
  command: sweep
  key: cases
- file: s_duplicate.yaml
  command: sweep
  key: cases[1].problem
- file: s_unknown_key.yaml
  command: sweep
  key: cases[0].weights
- file: s_binary.yaml
  command: sweep
  key: <file>
- file: m_mass_negative.yaml
  command: stand
  key: bodies[0].mass_kg
- file: m_inertia_nan.yaml
  command: stand
  key: bodies[0].inertia_kg_m2
- file: m_format.yaml
  command: stand
  key: format
- file: m_root_unknown.yaml
  command: stand
  key: root
- file: m_muscle_force_text.yaml
  command: stand
  key: muscles[0].max_isometric_force_N
- file: m_muscle_coordinate.yaml
  command: stand
  key: muscles[0].coordinates
- file: m_path_exponents.yaml
  command: stand
  key: muscles[0].path.exponents
- file: m_truncated.yaml
  command: stand
  key: <yaml>
- file: m_empty.yaml
  command: stand
  key: <top level>
- file: m_unknown_key.yaml
  command: stand
  key: colour
- file: m_binary.yaml
  command: stand
  key: <file>
