extends: ../../problems/base.yaml
case: bad
mesh: {intervals: 50.5}
