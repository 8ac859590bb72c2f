extends: ../../problems/base.yaml
case: bad
delay: {duration_s: -0.1}
