# Set 2, Cond4: k_theta = 200, medium effort priority, under delayed feedback: the weights of ../set2_cond4.yaml, the feedback law of law.yaml.
extends: [../set2_cond4.yaml, law.yaml]
case: set2_cond4_feedback
