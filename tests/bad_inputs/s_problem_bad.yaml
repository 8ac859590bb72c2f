format: colloc_balance.sweep/1
cases:
  - {problem: p_weight_negative.yaml}
