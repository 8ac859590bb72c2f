# Set 3, high effort priority, Cond5: k_theta = 300, under delayed feedback: the weights of ../set3_high_cond5.yaml, the feedback law of law.yaml.
extends: [../set3_high_cond5.yaml, law.yaml]
case: set3_high_cond5_feedback
