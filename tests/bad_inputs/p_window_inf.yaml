extends: ../../problems/base.yaml
case: bad
window_s: [0.0, .inf]
