# Set 2, Cond5: k_theta = 300, medium effort priority on the 3D model (formulation section 7)
extends: base.yaml
case: set2_cond5
weights: {k_x: 20.0, k_theta: 300.0, k_mu: 0.005}
