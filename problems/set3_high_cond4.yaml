# Set 3, high effort priority, Cond4: k_theta = 200 (formulation section 7)
extends: base.yaml
case: set3_high_cond4
weights: {k_x: 20.0, k_theta: 200.0, k_mu: 0.05}
