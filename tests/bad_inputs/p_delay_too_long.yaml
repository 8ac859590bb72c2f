extends: ../../problems/base.yaml
case: bad
delay: {duration_s: 1.49}
