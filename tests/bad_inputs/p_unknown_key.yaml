extends: ../../problems/base.yaml
case: bad
colour: blue
