extends: ../../problems/base.yaml
case: bad
model: nowhere.yaml
