# Set 1, CoM only, under delayed feedback from a co-contracting standing held by a fixed standing law of the task
# and joint signals (formulation section 12): the same weights as ../set1_com.yaml. The excitations after the delay
# are e_stand + K0 z(t - 0.1 s) + the optimised rectified law of the five task-level signals (CoM and trunk), z the
# CoM, trunk and joint signals: the joints are sensed for the standing law, the optimised gains read the task only.
# standing_law_0.2.npz (rightmost root -4.61 /s at quiet standing) was written by
#   colloc-balance stabilise problems/feedback/set1_trunk_joints.yaml --out LAW.npz                     (-2.585 /s)
#   colloc-balance stabilise problems/feedback/set1_trunk_joints.yaml --from LAW.npz --rounds 20 --out \
#       problems/feedback/standing_law_0.2.npz
# (the search does not read the file it writes); run it again after changing the model, the floor or the delay.
extends: set1_com.yaml
case: set1_com_joints_feedback
delay:
  standing_min_activation: 0.2   # co-contraction: quiet standing grows at 5.57 /s instead of 17.75 /s
control:
  mode: delayed_feedback
  feedback_delay_s: 0.1
  signals: [com_displacement, com_velocity, com_acceleration, trunk_angle, trunk_velocity, joint_angles,
            joint_velocities]
  gain_signals: [com_displacement, com_velocity, com_acceleration, trunk_angle, trunk_velocity]
  standing_law: standing_law_0.2.npz
  start: standing_law
# The end criteria as constraints, with a margin (0.8 of each limit): the law has no integral action, so the study's
# terminal terms alone let the body end 1.7 deg of trunk from standing (set1_trunk's weights, 60 intervals).
end_constraints: 0.8
# One mesh (the mesh loop off): a feedback NLP with 460 gain variables takes ~5 s an Ipopt iteration on 60 intervals.
# The figures are this mesh's, not converged ones. Measured on 60: the collocation is accepted, the policy replay
# leaves the trajectory (gap 46.7 deg): along this case's 18 deg hip flexion the closed loop is not stable.
mesh:
  intervals: 60
  convergence: {enabled: false}
solver:
  max_iterations: 300
  ipopt: {mu_strategy: adaptive}
