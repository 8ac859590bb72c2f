# Set 2, Cond5: k_theta = 300, medium effort priority, under delayed sensorimotor feedback (formulation section 12): the same weights as ../set2_cond5.yaml,
# the excitations after the delay a law of the CoM and trunk signals sensed 100 ms earlier.
extends: ../set2_cond5.yaml
case: set2_cond5_feedback
control:
  mode: delayed_feedback
  feedback_delay_s: 0.1      # the neural delay
  signals: [com_displacement, com_velocity, com_acceleration, trunk_angle, trunk_velocity]
  gains: per_muscle          # or: gains: synergies, synergies: 4
