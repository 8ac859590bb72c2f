# Set 3, high effort priority, Cond1: k_theta = 10, under delayed feedback: the weights of ../set3_high_cond1.yaml, the feedback law of law.yaml.
extends: [../set3_high_cond1.yaml, law.yaml]
case: set3_high_cond1_feedback
