# The delayed feedback law every case of this folder uses (formulation sections 11-12). Not a problem on its own:
# each case file reads its weights from its open-loop case, then this file:
#   extends: [../set2_cond4.yaml, law.yaml]
# After the 100 ms delay each excitation is e_stand + K0 z(t - 0.1 s) + the optimised rectified law of the five
# task-level signals (CoM displacement, velocity and acceleration, trunk angle and angular velocity), z the CoM, trunk
# and joint signals: the joints are sensed for the fixed standing law K0, the optimised gains read the task only.
# The standing law holds a co-contracting quiet standing (rightmost root -4.61 /s); standing_law_0.2.npz was written by
#   colloc-balance stabilise problems/feedback/set1_trunk.yaml --out LAW.npz                                  (-2.585 /s)
#   colloc-balance stabilise problems/feedback/set1_trunk.yaml --from LAW.npz --rounds 20 --out \
#       problems/feedback/standing_law_0.2.npz
# (the search does not read the file it writes; it reads no weights); run it again after changing the model, the
# floor or the delay.
# The law sets the excitation at every collocation point, so the excitations are the free (mesh) ones, not the spline.
excitation:
  parameterisation: mesh
delay:
  standing_min_activation: 0.2   # co-contraction: quiet standing grows at 5.57 /s instead of 17.75 /s
control:
  mode: delayed_feedback
  feedback_delay_s: 0.1          # the neural delay
  signals: [com_displacement, com_velocity, com_acceleration, trunk_angle, trunk_velocity, joint_angles,
            joint_velocities]
  gain_signals: [com_displacement, com_velocity, com_acceleration, trunk_angle, trunk_velocity]
  gains: per_muscle              # or: gains: synergies, synergies: 4
  # synergies: 4                 # with gains: synergies, the number of synergies the muscles share (1-50)
  # max_gain: 10.0               # the bound on every optimised gain, per signal scale (default 10)
  # rectification: none          # none: the law is linear in each signal; ramp (default): each signal direction
                                 # through the smooth ramp below, so the law is flat at quiet standing
  # The ramp is quadratic up to one signal scale (1 cm, 10 cm/s, 100 cm/s^2, 5 deg, 50 deg/s), linear beyond. With
  # the default 0.1 of a scale, set1_com's optimum put 3.4 excitation per cm on the CoM behind its start: the
  # residual tenths of a millimetre late in the window switched it on, the loop frozen there grew at +4 to +6 /s and
  # the replay fell (hip gap 30 deg). With 1.0 the same case is accepted (gap 0.48 deg) at a 0.5 % lower objective;
  # set2_cond1 and set2_cond4 are still rejected with it (gaps 3.6 and 4.6 deg), and 2.0 left set2_cond1 farther.
  rectification_width: 1.0
  # The law at every collocation point, Hermite-Simpson's midpoints too (their excitations set by the law, not the
  # average of the two nodes'): the dynamics there then see the excitation the replayed law gives. With the law at
  # the nodes only, each interval integrated alone under the law itself was off by up to 3.9e-3 deg (0.3e-3 with the
  # collocation's own excitations) and the loop amplified that: set2_cond1's replay left the collocation by 3.63 deg
  # (rejected); with the law at every point by 0.045 deg (accepted), at a 0.6 % higher objective (set1_com 0.48 ->
  # 0.061 deg, set1_trunk 0.28 -> 0.026 deg; 90 intervals).
  law_points: points
  # No price on the gains (gain_weight: 0): these cases are the study's cost under the law. On one profile the
  # objective is nearly flat across laws (a bound of 30 instead of 10 moved set1_com's by 0.003 % and its largest
  # gains to other muscles); gain_weight: 1 returns one law whatever the bound, at +0.05-0.08 % objective.
  # gain_weight: 1.0             # The price W of W x sum G^2 on the optimised gains (default 0).
  # feedforward: free            # an open-loop term added to the law, bounds -1..1 (default none; formulation
                                 # section 12)
  # feedforward_weight: 1.0      # its effort term's factor on k_mu x s_mu (default 1; only with feedforward: free)
  standing_law: standing_law_0.2.npz
  start: standing_law
# The end criteria as constraints, with a margin (0.8 of each limit): the law has no integral action, so the study's
# terminal terms alone let the body end 1.7 deg of trunk from standing (set1_trunk's weights, 60 intervals).
end_constraints: 0.8
# One mesh (the mesh loop off): a feedback NLP with 460 gain variables takes ~5 s an Ipopt iteration on 60 intervals
# and ~10 on 90, and the loop would solve several larger meshes. The figures are this mesh's, not converged ones.
mesh:
  intervals: 90
  convergence: {enabled: false}
solver:
  max_iterations: 300
  ipopt: {mu_strategy: adaptive}
