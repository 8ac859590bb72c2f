# Set 3, high effort priority, Cond2: k_theta = 50 (formulation section 7)
extends: base.yaml
case: set3_high_cond2
weights: {k_x: 20.0, k_theta: 50.0, k_mu: 0.05}
