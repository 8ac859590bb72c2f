# Set 3, low effort priority, Cond3: k_theta = 100, under delayed feedback: the weights of ../set3_low_cond3.yaml, the feedback law of law.yaml.
extends: [../set3_low_cond3.yaml, law.yaml]
case: set3_low_cond3_feedback
