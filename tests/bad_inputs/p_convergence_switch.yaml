extends: ../../problems/base.yaml
case: bad
mesh: {convergence: false}
