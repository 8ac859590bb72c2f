format: colloc_balance.problem/1
case: bad
model: ../../models/gait2392_sagittal.yaml
