extends: p_extends_cycle_a.yaml
case: bad
