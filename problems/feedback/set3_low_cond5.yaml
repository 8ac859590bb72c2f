# Set 3, low effort priority, Cond5: k_theta = 300, under delayed feedback: the weights of ../set3_low_cond5.yaml, the feedback law of law.yaml.
extends: [../set3_low_cond5.yaml, law.yaml]
case: set3_low_cond5_feedback
