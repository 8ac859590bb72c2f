extends: ../../problems/base.yaml
case: bad
effort_scale: .nan
