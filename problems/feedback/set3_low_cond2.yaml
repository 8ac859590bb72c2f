# Set 3, low effort priority, Cond2: k_theta = 50, under delayed feedback: the weights of ../set3_low_cond2.yaml, the feedback law of law.yaml.
extends: [../set3_low_cond2.yaml, law.yaml]
case: set3_low_cond2_feedback
