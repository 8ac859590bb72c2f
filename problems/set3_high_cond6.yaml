# Set 3, high effort priority, Cond6: k_theta = 400 (formulation section 7)
extends: base.yaml
case: set3_high_cond6
weights: {k_x: 20.0, k_theta: 400.0, k_mu: 0.05}
