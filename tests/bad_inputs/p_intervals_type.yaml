extends: ../../problems/base.yaml
case: bad
mesh: {intervals: fifty}
