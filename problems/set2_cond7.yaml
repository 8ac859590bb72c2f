# Set 2, Cond7: k_theta = 500, medium effort priority (formulation section 7)
extends: base.yaml
case: set2_cond7
weights: {k_x: 20.0, k_theta: 500.0, k_mu: 0.005}
