# Set 3, high effort priority, Cond4: k_theta = 200, under delayed feedback: the weights of ../set3_high_cond4.yaml, the feedback law of law.yaml.
extends: [../set3_high_cond4.yaml, law.yaml]
case: set3_high_cond4_feedback
