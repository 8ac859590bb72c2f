# One feedback law for a family of ramp-and-hold translations (formulation section 12): equal
# displacement (10 cm), peak accelerations 0.2-0.4 g and peak velocities 25-40 cm/s, solved together
# with one shared set of gains (the costs summed). The weights are Set 2, Cond4's.
extends: set2_cond4.yaml
case: family_ramp_hold
# Every profile is solved alone first (OUT/family_ramp_hold/alone/, kept once finished), then the family from those
# optima with one fit of the shared gains. From control.start instead (family_start: together) the three profiles
# began at an objective of 1.37e9 (inf_pr 4.7) and were at 9.4e8 after 12 iterations; alone they end at 1.2-2.3e5.
family_start: alone
perturbations:
  - {name: a020_v25, peak_acceleration_g: 0.2, peak_velocity_cm_s: 25.0}
  - {name: a030_v35, peak_acceleration_g: 0.3, peak_velocity_cm_s: 35.0}
  - {name: a040_v40, peak_acceleration_g: 0.4, peak_velocity_cm_s: 40.0}
mesh:
  convergence: {enabled: false}   # a family is solved on its mesh (the refinement loop is per profile)
