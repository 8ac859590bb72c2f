# Set 2, Cond1: k_theta = 10, medium effort priority (formulation section 7)
extends: base.yaml
case: set2_cond1
weights: {k_x: 20.0, k_theta: 10.0, k_mu: 0.005}
