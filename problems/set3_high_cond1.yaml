# Set 3, high effort priority, Cond1: k_theta = 10 (formulation section 7)
extends: base.yaml
case: set3_high_cond1
weights: {k_x: 20.0, k_theta: 10.0, k_mu: 0.05}
