format: colloc_balance.sweep/1
cases: {a: 1}
