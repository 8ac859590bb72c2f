# Set 2, Cond6: k_theta = 400, medium effort priority on the 3D model (formulation section 7)
extends: base.yaml
case: set2_cond6
weights: {k_x: 20.0, k_theta: 400.0, k_mu: 0.005}
