format: colloc_balance.sweep/0
cases: []
