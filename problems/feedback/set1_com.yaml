# Set 1, CoM only, under delayed feedback: the weights of ../set1_com.yaml, the feedback law of law.yaml.
extends: [../set1_com.yaml, law.yaml]
case: set1_com_feedback
