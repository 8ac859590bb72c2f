# Set 2, Cond1: k_theta = 10, medium effort priority, under delayed feedback: the weights of ../set2_cond1.yaml, the feedback law of law.yaml.
extends: [../set2_cond1.yaml, law.yaml]
case: set2_cond1_feedback
