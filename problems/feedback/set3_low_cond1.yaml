# Set 3, low effort priority, Cond1: k_theta = 10, under delayed feedback: the weights of ../set3_low_cond1.yaml, the feedback law of law.yaml.
extends: [../set3_low_cond1.yaml, law.yaml]
case: set3_low_cond1_feedback
