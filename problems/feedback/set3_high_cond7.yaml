# Set 3, high effort priority, Cond7: k_theta = 500, under delayed feedback: the weights of ../set3_high_cond7.yaml, the feedback law of law.yaml.
extends: [../set3_high_cond7.yaml, law.yaml]
case: set3_high_cond7_feedback
