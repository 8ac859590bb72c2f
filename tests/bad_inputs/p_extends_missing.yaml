extends: nowhere.yaml
case: bad
