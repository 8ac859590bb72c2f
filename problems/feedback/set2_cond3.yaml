# Set 2, Cond3: k_theta = 100, medium effort priority, under delayed feedback: the weights of ../set2_cond3.yaml, the feedback law of law.yaml.
extends: [../set2_cond3.yaml, law.yaml]
case: set2_cond3_feedback
