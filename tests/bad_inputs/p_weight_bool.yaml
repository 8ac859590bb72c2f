extends: ../../problems/base.yaml
case: bad
weights: {k_x: true, k_theta: 0, k_mu: 0.005}
