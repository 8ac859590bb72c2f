format: colloc_balance.sweep/1
cases:
  - {problem: ../../problems/set1_com.yaml, warm_start: set1_trunk}
  - {problem: ../../problems/set1_trunk.yaml, warm_start: set1_com}
