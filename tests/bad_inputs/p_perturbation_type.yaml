extends: ../../problems/base.yaml
case: bad
perturbation: {type: sine}
