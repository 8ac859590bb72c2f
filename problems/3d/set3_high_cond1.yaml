# Set 3, high effort priority, Cond1: k_theta = 10 on the 3D model (formulation section 7)
extends: base.yaml
case: set3_high_cond1
weights: {k_x: 20.0, k_theta: 10.0, k_mu: 0.05}
# As on the sagittal model (../set3_high_cond1.yaml): the study's cost alone ends with the trunk past 1 deg
# (1.175 deg here), so the NLP holds the end criteria at 0.95 of their limits.
end_constraints: 0.95
