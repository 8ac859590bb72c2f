extends: ../../problems/base.yaml
case: bad
mesh: {intervals: 100000000}
