extends: ../../problems/base.yaml
case: a/b
