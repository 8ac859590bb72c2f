# Set 3, high effort priority, Cond7: k_theta = 500 (formulation section 7)
extends: base.yaml
case: set3_high_cond7
weights: {k_x: 20.0, k_theta: 500.0, k_mu: 0.05}
