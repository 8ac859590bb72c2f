extends: ../../problems/base.yaml
case: bad
bounds: {joints_deg: {elbow_flexion: [0.0, 90.0]}}
