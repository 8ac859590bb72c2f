# Set 1, trunk only (formulation section 7)
extends: base.yaml
case: set1_trunk
weights: {k_x: 0.0, k_theta: 500.0, k_mu: 0.005}
