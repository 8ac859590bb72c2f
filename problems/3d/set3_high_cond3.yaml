# Set 3, high effort priority, Cond3: k_theta = 100 on the 3D model (formulation section 7)
extends: base.yaml
case: set3_high_cond3
weights: {k_x: 20.0, k_theta: 100.0, k_mu: 0.05}
