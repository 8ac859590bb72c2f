# An example population: three subjects, each the shipped model and problem files with a few
# constants changed (any dotted problem key; model constants under model_overrides).
format: colloc_balance.population/1
description: weaker muscles, a longer neural delay, a heavier body
sweep: table2.yaml
subjects:
  - name: strength_minus_30pct
    set: {model_overrides.strength_scale: 0.7}
  - name: delay_150ms
    set: {delay.duration_s: 0.15}
  - name: mass_plus_20pct
    set: {model_overrides.body_mass_scale: 1.2}
