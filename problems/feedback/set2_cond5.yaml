# Set 2, Cond5: k_theta = 300, medium effort priority, under delayed feedback: the weights of ../set2_cond5.yaml, the feedback law of law.yaml.
extends: [../set2_cond5.yaml, law.yaml]
case: set2_cond5_feedback
