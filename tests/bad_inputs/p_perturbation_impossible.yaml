extends: ../../problems/base.yaml
case: bad
perturbation: {displacement_cm: 1.0}
