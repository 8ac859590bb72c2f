extends: ../../problems/base.yaml
case: bad
bounds: {joints_deg: {knee_flexion: [90.0, 0.0]}}
