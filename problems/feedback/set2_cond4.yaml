# Set 2, Cond4: k_theta = 200, medium effort priority, under delayed sensorimotor feedback (formulation section 12): the same weights as ../set2_cond4.yaml,
# the excitations after the delay a law of the CoM and trunk signals sensed 100 ms earlier.
extends: ../set2_cond4.yaml
case: set2_cond4_feedback
control:
  mode: delayed_feedback
  feedback_delay_s: 0.1      # the neural delay
  signals: [com_displacement, com_velocity, com_acceleration, trunk_angle, trunk_velocity]
  gains: per_muscle          # or: gains: synergies, synergies: 4
