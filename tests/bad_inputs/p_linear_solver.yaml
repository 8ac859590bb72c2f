extends: ../../problems/base.yaml
case: bad
solver: {linear_solver: pardiso}
