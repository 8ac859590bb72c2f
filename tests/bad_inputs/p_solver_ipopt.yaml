extends: ../../problems/base.yaml
case: bad
solver: {ipopt: max_iter=5}
