# Set 3, low effort priority, Cond7: k_theta = 500 (formulation section 7)
extends: base.yaml
case: set3_low_cond7
weights: {k_x: 20.0, k_theta: 500.0, k_mu: 0.0005}
