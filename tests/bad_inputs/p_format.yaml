extends: ../../problems/base.yaml
case: bad
format: colloc_balance.problem/2
