# Shared settings of the 23 cases of the study (SPEC sections 2, 5-8). Case files `extends` this file.
# Units at this edge follow the key names: cm, cm/s, g, s, deg; the cost's own units (SPEC section 6).
format: colloc_balance.problem/1
case: base
model: ../models/gait2392_sagittal.yaml
perturbation:
  type: ramp_hold          # or: type: trace, file: my_trace.csv (columns time_s, displacement_m|cm|mm)
  direction: backward      # the floor slides backward under the feet
  peak_acceleration_g: 0.4
  peak_velocity_cm_s: 35.0
  displacement_cm: 10.0
  onset_s: 0.0
window_s: [0.0, 1.5]
mesh:
  intervals: 50            # piecewise uniform, nodes at 0.1 s and 1.485 s
  scheme: hermite-simpson  # or trapezoidal
excitation:
  parameterisation: mesh   # one value per mesh node (linear in between); or spline (cubic through knots)
  knots: 15                # spline only: equally spaced from the end of the delay to the window end
delay:
  duration_s: 0.1
  excitation: quiet_standing   # or free_constant (constant, static equilibrium at t = 0)
weights: {k_x: 20.0, k_theta: 0.0, k_mu: 0.005}
terminal_weights: {k_xf: 1.0e4, k_vf: 1.0e5, k_af: 1.0, k_thetaf: 2.0e4, k_omegaf: 1.0e8}
terminal_window_s: [1.485, 1.5]
effort_scale: 2700.0
muscle:
  tendon: elastic          # or rigid
bounds:
  activation: [0.01, 1.0]
  joints_deg:
    ankle_dorsiflexion: [-40.0, 30.0]
    knee_flexion: [-5.0, 90.0]
    hip_flexion: [-30.0, 90.0]
solver:
  max_iterations: 1000
  tolerance: 1.0e-6
  constraint_tolerance: 1.0e-6
  linear_solver: mumps     # ma27/ma57/ma86/ma97 when an HSL library is installed
  hessian: exact           # or limited-memory
  derivatives: structured  # per-point derivatives + chain rule (~1 s set-up); or expanded (CasADi on the whole graph, ~20 s)
  print_level: 5
acceptance: {com_cm: 0.5, com_vel_cm_s: 1.0, trunk_deg: 1.0}
