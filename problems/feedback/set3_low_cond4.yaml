# Set 3, low effort priority, Cond4: k_theta = 200, under delayed feedback: the weights of ../set3_low_cond4.yaml, the feedback law of law.yaml.
extends: [../set3_low_cond4.yaml, law.yaml]
case: set3_low_cond4_feedback
