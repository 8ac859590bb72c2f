# Set 2, Cond3: k_theta = 100, medium effort priority (formulation section 7)
extends: base.yaml
case: set2_cond3
weights: {k_x: 20.0, k_theta: 100.0, k_mu: 0.005}
