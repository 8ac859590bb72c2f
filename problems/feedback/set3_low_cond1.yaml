# Set 3, low effort priority, Cond1: k_theta = 10, under delayed sensorimotor feedback (formulation section 12): the same weights as ../set3_low_cond1.yaml,
# the excitations after the delay a law of the CoM and trunk signals sensed 100 ms earlier.
extends: ../set3_low_cond1.yaml
case: set3_low_cond1_feedback
control:
  mode: delayed_feedback
  feedback_delay_s: 0.1      # the neural delay
  signals: [com_displacement, com_velocity, com_acceleration, trunk_angle, trunk_velocity]
  gains: per_muscle          # or: gains: synergies, synergies: 4
