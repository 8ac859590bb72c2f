extends: ../../problems/base.yaml
case: bad
bounds: {activation: [0.0, 1.0]}
