extends: ../../problems/base.yaml
case: bad
acceptance: {joint_speed_deg_s: 0}
