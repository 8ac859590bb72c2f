format: colloc_balance.sweep/1
cases:
  - {problem: ../../problems/set1_com.yaml, warm_start: set9}
