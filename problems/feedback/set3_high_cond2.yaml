# Set 3, high effort priority, Cond2: k_theta = 50, under delayed sensorimotor feedback (formulation section 12): the same weights as ../set3_high_cond2.yaml,
# the excitations after the delay a law of the CoM and trunk signals sensed 100 ms earlier.
extends: ../set3_high_cond2.yaml
case: set3_high_cond2_feedback
control:
  mode: delayed_feedback
  feedback_delay_s: 0.1      # the neural delay
  signals: [com_displacement, com_velocity, com_acceleration, trunk_angle, trunk_velocity]
  gains: per_muscle          # or: gains: synergies, synergies: 4
