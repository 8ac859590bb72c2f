# Beyond the study: the floor slides toward the right under both feet, each leg's excitations free
# (Set 1 CoM-only weights; CoM and trunk signals are measured along the direction of the motion).
extends: base.yaml
case: sideways_right
perturbation: {direction_deg: 90}
excitation: {legs: independent}
weights: {k_x: 20.0, k_theta: 0.0, k_mu: 0.005}
