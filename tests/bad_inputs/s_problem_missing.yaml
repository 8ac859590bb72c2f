format: colloc_balance.sweep/1
cases:
  - {problem: nowhere.yaml}
