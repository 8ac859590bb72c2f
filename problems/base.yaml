# Shared settings of the 23 cases of the study (formulation sections 2, 5-8). Case files `extends` this file.
# `extends: other.yaml` reads another file first and overrides it key by key; `extends: [a.yaml, b.yaml]` reads
# them in order (b over a), then the file's own keys (problems/feedback/: a case's weights, then the shared law).
# Units at this edge follow the key names: cm, cm/s, g, s, deg; the cost's own units (formulation section 6).
format: colloc_balance.problem/1   # the layout of problem files; refused if unknown
case: base                 # the case's name: its output folder, OUT/<case>/
model: ../models/gait2392_sagittal.yaml  # the model file, relative to this file
perturbation:
  type: ramp_hold          # or: type: trace, file: my_trace.csv (columns time_s, displacement_m|cm|mm)
  direction: backward      # the floor slides backward under the feet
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
  # Mesh convergence: solve on the mesh above, refine, re-solve, until two successive meshes agree; every mesh
  # is recorded in summary.json (mesh.history). Under the spline every interval is halved; under free excitations
  # the intervals where the excitations change most (interval length x largest excitation change across it) are
  # split. Each new mesh starts from the previous optimum carried over (3D, spline: from the default guess).
  convergence:
    enabled: true          # false: the figures are those of the mesh above
    objective_rel_tol: 0.005   # two meshes agree: objective within 0.5 % ...
    peak_deg_tol: 0.1          # ... every angle peak within 0.1 deg ...
    peak_cm_tol: 0.02          # ... and the CoM peak within 0.02 cm
    max_rounds: 6              # refinements after the first mesh
    max_intervals: 600         # never a mesh larger than this (a round that would exceed it splits the neediest
                               # intervals only, up to it)
    split: 4                   # the worst intervals are split into up to 4 parts a round
    min_refined_fraction: 0.25 # ... and at least a quarter of the intervals into 2 or more
    min_interval_s: 0.0001     # no interval shorter than 0.1 ms
    resolved_at_min_interval: true  # an interval the indicator points at that is already this short counts as
                               # resolved (a switch placed to 0.1 ms; activations filter at >= 15 ms); false: it
                               # ends the loop NOT converged
    state_tol_deg: 0.01        # split an interval whose integration alone misses its end node by > 0.01 deg
    # refine_by: auto          # auto: uniform halving under the spline, the excitation indicator under free
                               # excitations; or uniform, states (per-interval integration error), excitations
    # refined_start: auto      # auto: previous, the previous optimum carried over (warm, its objective scaled as
                               # at the default guess, its spline projected into the excitation bounds; at most
                               # 1.5x the last cold solve's iterations per halving of the intervals since it, else
                               # the mesh is solved cold); or default
                               # (the default guess), primal (the carried point, cold barrier)
    warm_mu_init: 1.0e-8       # Ipopt's initial barrier parameter on a refined mesh
    retry_on_rise: true        # free excitations: a refined mesh whose objective rose above the previous mesh's by
                               # more than objective_rel_tol is solved from the default guess too; the lower
                               # optimum is kept (under the spline the objective rises with the mesh: no retry)
excitation:
  parameterisation: spline # the study's: after the delay, the not-a-knot cubic through 15 equally spaced knots
                           # (the first is the delay excitation); or mesh: free excitations, one value per mesh
                           # node (linear in between), a richer control whose optimum is bang-bang and needs
                           # hundreds of intervals to converge
  knots: 15                # spline only: equally spaced from the end of the delay to the window end
delay:
  duration_s: 0.1          # the neural delay, counted from the window start: no response before it (with a
                           # later onset_s, give onset plus the delay)
  excitation: quiet_standing   # or free_constant (constant, static equilibrium at t = 0)
  # standing_min_activation: 0.1  # quiet standing with every activation >= 0.1 (co-contraction: a stiffer
                                 # start, slower standing instability; default the lower activation bound)
weights: {k_x: 20.0, k_theta: 0.0, k_mu: 0.005}  # the case's weighting: CoM, trunk, effort (formulation section 6)
terminal_weights: {k_xf: 1.0e4, k_vf: 1.0e5, k_af: 1.0, k_thetaf: 2.0e4, k_omegaf: 1.0e8}  # over the terminal
                           # window: CoM position, velocity, acceleration, trunk angle, trunk angular velocity
terminal_window_s: [1.485, 1.5]  # where the terminal terms are summed (they pull the end toward standing)
# effort_scale (s_mu of the cost): omit it for the calibrated value of the effort measure
# (activation_squared 2700, activation_cubed 5040, volume_weighted_activation_squared 1790: the same
# effort term along the set2_cond3 optimum, benchmarks/effort_scale.py), or give a number.
effort:
  measure: activation_squared  # sum a^2 (the study's); activation_cubed: sum a^3;
                               # volume_weighted_activation_squared: sum w a^2, w ~ max force x optimal fibre length
  # excitation_weight: 0.1     # not the study's cost: r x k_mu x s_mu x S[sum e^2] on the excitations as well
                               # (default 0; formulation section 6)
muscle:
  tendon: elastic          # or rigid
bounds:
  activation: [0.01, 1.0]  # every excitation and activation (a floor above 0: a muscle never fully off)
  joints_deg:              # joint-angle bounds at every point (flexion +; ankle: dorsiflexion +)
    ankle_dorsiflexion: [-40.0, 30.0]
    knee_flexion: [-5.0, 90.0]
    hip_flexion: [-30.0, 90.0]
solver:
  max_iterations: 1000     # Ipopt's cap on each solve (a mesh, a start)
  tolerance: 1.0e-6        # Ipopt's tol (scaled KKT error)
  constraint_tolerance: 1.0e-6  # Ipopt's constr_viol_tol (largest constraint violation, unscaled)
  linear_solver: mumps     # ma27/ma57/ma86/ma97 when an HSL library is installed
  hessian: exact           # or limited-memory
  derivatives: structured  # per-point derivatives + chain rule (~1 s set-up); or expanded (CasADi on the whole graph, ~20 s)
  compile: false           # true: the per-point derivatives as compiled code (needs a C compiler; built once per
                           # model into ~/.cache/colloc_balance, or $COLLOC_BALANCE_CACHE); the same answer, faster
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
# The end criteria above (CoM, CoM velocity, trunk) also as constraints of the NLP on the last point, at this
# fraction of their limits (e.g. 0.8); null: only the terminal cost terms pull the end toward standing.
end_constraints: null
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
#   cop_toe_limit_m: 0.15              # the toe end of the support, root-body frame
#   body_mass_scale: 1.2               # every body's mass and inertia x 1.2
