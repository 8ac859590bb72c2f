extends: ../../problems/base.yaml
case: bad
perturbation: {type: trace, file: nowhere.csv}
