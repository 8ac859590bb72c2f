# Set 2, Cond2: k_theta = 50, medium effort priority, under delayed feedback: the weights of ../set2_cond2.yaml, the feedback law of law.yaml.
extends: [../set2_cond2.yaml, law.yaml]
case: set2_cond2_feedback
