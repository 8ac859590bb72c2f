extends: ../../problems/base.yaml
case: bad
effort: {measure: activation_quartic}
