# Set 2, Cond4: k_theta = 200, medium effort priority on the 3D model (formulation section 7)
extends: base.yaml
case: set2_cond4
weights: {k_x: 20.0, k_theta: 200.0, k_mu: 0.005}
