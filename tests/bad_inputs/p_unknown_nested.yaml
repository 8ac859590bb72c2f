extends: ../../problems/base.yaml
case: bad
mesh: {intervalz: 50}
