# Set 3, high effort priority, Cond2: k_theta = 50, under delayed feedback: the weights of ../set3_high_cond2.yaml, the feedback law of law.yaml.
extends: [../set3_high_cond2.yaml, law.yaml]
case: set3_high_cond2_feedback
