# Set 2, Cond7: k_theta = 500, medium effort priority, under delayed feedback: the weights of ../set2_cond7.yaml, the feedback law of law.yaml.
extends: [../set2_cond7.yaml, law.yaml]
case: set2_cond7_feedback
