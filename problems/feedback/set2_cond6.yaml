# Set 2, Cond6: k_theta = 400, medium effort priority, under delayed feedback: the weights of ../set2_cond6.yaml, the feedback law of law.yaml.
extends: [../set2_cond6.yaml, law.yaml]
case: set2_cond6_feedback
