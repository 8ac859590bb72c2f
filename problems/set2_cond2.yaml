# Set 2, Cond2: k_theta = 50, medium effort priority (formulation section 7)
extends: base.yaml
case: set2_cond2
weights: {k_x: 20.0, k_theta: 50.0, k_mu: 0.005}
