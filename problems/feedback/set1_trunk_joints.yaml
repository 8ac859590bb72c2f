# Set 1, trunk only, under delayed feedback that senses the joints too, from a co-contracting standing held by a
# fixed standing law (formulation section 12): the same weights as ../set1_trunk.yaml. The excitations after the
# delay are e_stand + K0 z(t - 0.1 s) + the optimised rectified law of z, z the CoM, trunk and joint signals.
# standing_law_0.2.npz was written by
#   colloc-balance stabilise problems/feedback/set1_trunk_joints.yaml --out problems/feedback/standing_law_0.2.npz
# (the search does not read the file it writes); run it again after changing the model, the floor or the delay.
extends: set1_trunk.yaml
case: set1_trunk_joints_feedback
delay:
  standing_min_activation: 0.2   # co-contraction: quiet standing grows at 5.57 /s instead of 17.75 /s
control:
  mode: delayed_feedback
  feedback_delay_s: 0.1
  signals: [com_displacement, com_velocity, com_acceleration, trunk_angle, trunk_velocity, joint_angles,
            joint_velocities]
  standing_law: standing_law_0.2.npz
  start: standing_law
# One mesh of 60 intervals (the mesh loop off): a feedback NLP with 1,012 gain variables takes ~10-20 s an Ipopt
# iteration here, and the loop would solve several larger meshes. The figures are this mesh's, not converged ones.
# Measured: on 30 intervals (50 ms each) the policy replay left the trajectory by 1.37 deg (the law acts only at
# the nodes in the NLP, continuously in the replay); on 60 by 0.22 deg.
mesh:
  intervals: 60
  convergence: {enabled: false}
solver:
  max_iterations: 300
  ipopt: {mu_strategy: adaptive}   # measured on 60 intervals: Solved_To_Acceptable_Level, 91 iterations, 1,536 s
                                   # (one thread, beside a 2-worker sweep); the default monotone update crawls
                                   # (~1e-4 of the objective a step)
