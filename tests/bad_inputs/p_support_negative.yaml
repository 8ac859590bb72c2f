extends: ../../problems/base.yaml
case: bad
support: {friction_coefficient: -0.6}
