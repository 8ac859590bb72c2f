# Set 3, high effort priority, Cond1: k_theta = 10 (formulation section 7)
extends: base.yaml
case: set3_high_cond1
weights: {k_x: 20.0, k_theta: 10.0, k_mu: 0.05}
# Under the study's cost alone this weighting's optimum ends with the trunk at 1.14 deg, past the semi-static
# end's 1 deg (the terminal terms are outweighed by the effort at this price); the NLP holds the end criteria at
# 0.95 of their limits instead, which raises the objective by 0.005 % (docs/validation.md, section 5).
end_constraints: 0.95
