# Set 3, low effort priority, Cond5: k_theta = 300 (formulation section 7)
extends: base.yaml
case: set3_low_cond5
weights: {k_x: 20.0, k_theta: 300.0, k_mu: 0.0005}
