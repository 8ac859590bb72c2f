extends: ../../problems/base.yaml
case: bad
window_s: [1.5, 0.0]
