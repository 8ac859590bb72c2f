# Set 1, CoM only on the 3D model (formulation section 7)
extends: base.yaml
case: set1_com
weights: {k_x: 20.0, k_theta: 0.0, k_mu: 0.005}
