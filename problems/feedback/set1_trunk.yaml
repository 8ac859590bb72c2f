# Set 1, trunk only, under delayed feedback: the weights of ../set1_trunk.yaml, the feedback law of law.yaml.
extends: [../set1_trunk.yaml, law.yaml]
case: set1_trunk_feedback
