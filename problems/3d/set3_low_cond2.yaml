# Set 3, low effort priority, Cond2: k_theta = 50 on the 3D model (formulation section 7)
extends: base.yaml
case: set3_low_cond2
weights: {k_x: 20.0, k_theta: 50.0, k_mu: 0.0005}
