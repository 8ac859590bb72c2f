# Set 3, low effort priority, Cond6: k_theta = 400, under delayed feedback: the weights of ../set3_low_cond6.yaml, the feedback law of law.yaml.
extends: [../set3_low_cond6.yaml, law.yaml]
case: set3_low_cond6_feedback
