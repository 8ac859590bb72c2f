extends: ../../problems/base.yaml
case: bad
mesh: {scheme: euler}
