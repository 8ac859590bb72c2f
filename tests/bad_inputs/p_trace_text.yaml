extends: ../../problems/base.yaml
case: bad
perturbation: {type: trace, file: t_text.csv}
