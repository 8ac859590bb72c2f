extends: ../../problems/base.yaml
case: bad
weights: {k_x: 20, k_theta: 0,
