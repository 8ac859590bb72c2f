extends: ../../problems/base.yaml
case: bad
terminal_window_s: [1.6, 1.7]
