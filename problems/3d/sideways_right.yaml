# Beyond the study: the floor slides toward the right under both feet, each leg's excitations free
# (Set 1 CoM-only weights; CoM and trunk signals are measured along the direction of the motion).
extends: base.yaml
case: sideways_right
perturbation: {direction_deg: 90}
excitation: {legs: independent}
weights: {k_x: 20.0, k_theta: 0.0, k_mu: 0.005}
# The whole model (a sideways motion is not symmetric): one 50-interval mesh takes 7-10 minutes on 2 cores, so the
# mesh loop is off and the figures are that mesh's; --set mesh.convergence.enabled=true converges it (hours).
mesh: {convergence: {enabled: false}}
