extends: ../../problems/base.yaml
case: bad
window_s: from 0 to 1.5
