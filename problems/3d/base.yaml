# Shared settings of the 23 cases on the 3D model (both legs, 92 muscles, feet held on the platform).
# Case files in this folder `extend` this file; it repeats the sagittal base.yaml except where marked 3D.
# Units at this edge follow the key names: cm, cm/s, g, s, deg; the cost's own units (formulation section 6).
format: colloc_balance.problem/1   # the layout of problem files; refused if unknown
case: base                 # the case's name: its output folder, OUT/<case>/
model: ../../models/gait2392_3d.yaml   # 3D: the model file, relative to this file
# symmetry: auto         # 3D: auto solves these backward cases (identical legs) on the model's symmetric half, the
                         # pelvis's sagittal coordinates and the right leg, read back on the whole model; none: the
                         # whole model; sagittal: insist on the half (refused where the motion need not stay symmetric)
# tree_root: calcn_r      # 3D: the tree rooted at the right foot (welded to the platform), the floating pelvis
                         # and the locked mtp joints gone: the same mechanics, 12 coordinates instead of 20
perturbation:
  type: ramp_hold          # or: type: trace, file: my_trace.csv (columns time_s, displacement_m|cm|mm)
  direction_deg: 0         # 3D: the floor's direction of motion, 0 backward, 90 toward the right, 180 forward
  peak_acceleration_g: 0.4 # peak platform acceleration (g = 9.80665 m/s^2)
  peak_velocity_cm_s: 35.0 # peak platform velocity
  displacement_cm: 10.0    # total platform travel (the ramp and hold meets all three exactly)
  onset_s: 0.0             # when the platform starts to move, from the window start
window_s: [0.0, 1.5]       # the simulated window (start, end)
mesh:
  intervals: 50            # piecewise uniform, nodes at 0.1 s and 1.485 s
  scheme: hermite-simpson  # or trapezoidal
  refine: []               # denser regions, e.g. [{from_s: 0.1, to_s: 0.5, factor: 3}]: the burst after the
                           # delay on 3x shorter intervals (same interval count)
  # Mesh convergence as on the sagittal model (keys and tolerances in ../base.yaml): every interval halved until
  # two successive meshes agree, each refined mesh from the previous optimum carried over. 3D: each mesh of the
  # symmetric half costs minutes on 2 cores, of the whole model
  # several times more; --set mesh.convergence.enabled=false solves the mesh above alone.
  convergence:
    enabled: true
excitation:
  parameterisation: spline # the study's: after the delay, the not-a-knot cubic through 15 equally spaced knots;
                           # or mesh: free excitations, one value per mesh node (linear in between)
  knots: 15                # spline only: equally spaced from the end of the delay to the window end
  legs: identical          # 3D: each left muscle's excitation equals its right mate's (the study); or independent
delay:
  duration_s: 0.1          # the neural delay, counted from the window start: no response before it (with a
                           # later onset_s, give onset plus the delay)
  excitation: quiet_standing   # or free_constant (constant, static equilibrium at t = 0)
weights: {k_x: 20.0, k_theta: 0.0, k_mu: 0.005}  # the case's weighting: CoM, trunk, effort (formulation section 6)
terminal_weights: {k_xf: 1.0e4, k_vf: 1.0e5, k_af: 1.0, k_thetaf: 2.0e4, k_omegaf: 1.0e8}  # over the terminal
                           # window: CoM position, velocity, acceleration, trunk angle, trunk angular velocity
terminal_window_s: [1.485, 1.5]  # where the terminal terms are summed (they pull the end toward standing)
# 3D: effort_scale 1350, half the sagittal model's 2700: the 3D model counts every muscle of both legs,
# the sagittal one each lumped pair once, so for a symmetric motion the effort term is the same and the
# two models' optima are comparable.
effort_scale: 1350
effort:
  measure: activation_squared  # sum a^2 (the study's); activation_cubed: sum a^3;
                               # volume_weighted_activation_squared: sum w a^2, w ~ max force x optimal fibre length
muscle:
  tendon: elastic          # or rigid
bounds:
  activation: [0.01, 1.0]  # every excitation and activation (a floor above 0: a muscle never fully off)
  joints_deg: {}           # 3D: the model's ranges (the path-fit box; hip adduction and rotation +-20 deg)
solver:
  max_iterations: 1000     # Ipopt's cap on each solve (a mesh, a start)
  tolerance: 1.0e-6        # Ipopt's tol (scaled KKT error)
  constraint_tolerance: 1.0e-6  # Ipopt's constr_viol_tol (largest constraint violation, unscaled)
  linear_solver: mumps     # ma27/ma57/ma86/ma97 when an HSL library is installed
  hessian: exact           # or limited-memory
  derivatives: structured  # per-point derivatives + chain rule (~1 s set-up); or expanded (CasADi on the whole graph, ~20 s)
  print_level: 5           # Ipopt's output, 0 (none) to 12; --print-level overrides it
# Acceptance of a solution. joint_speed_deg_s is also a bound of the NLP on every joint speed at the
# last point (the semi-static end); the stabilised replay may end up to 1 deg/s faster.
acceptance:
  com_cm: 0.5                  # |CoM - initial| at the end
  com_vel_cm_s: 1.0            # |CoM velocity| at the end
  trunk_deg: 1.0               # |trunk angle| at the end
  joint_speed_deg_s: 2.0       # every |joint speed| at the end
  max_joint_gap_deg: 1.0       # stabilised replay: largest joint-angle gap to the collocation trajectory
  max_feedback_correction: 0.05  # stabilised replay: largest |K dy| on any excitation
# Feet in place: optional path constraints (off when absent or null); always reported.
support:
  vertical_force_band_N: null  # e.g. 200: |vertical reaction - body weight| <= 200 N
  friction_coefficient: null   # e.g. 0.6: |horizontal reaction| <= 0.6 x vertical reaction
# Model constants changed for this problem without editing the model file (a subject of a
# population, a point of a sensitivity study); part of the configuration hash. All optional:
# model_overrides:
#   strength_scale: 0.7                # every muscle's max isometric force x 0.7
#   strength_scale_of: {soleus: 0.5, "*_gas": 0.8}   # muscle names or fnmatch patterns, on top
#   activation_time_constant_s: 0.02   # (model: 0.015)
#   deactivation_time_constant_s: 0.08 # (model: 0.060)
#   tendon_strain_at_one_norm_force: 0.06  # (model: 0.049)
#   body_mass_scale: 1.2               # every body's mass and inertia x 1.2
