extends: p_extends_cycle_b.yaml
case: bad
