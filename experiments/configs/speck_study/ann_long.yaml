# ann.yaml for four times as long (12000 steps on the same cosine schedule shape): the 3000-step ANN
# had not learnt the rates (validation rate ratio 1.00) and was still improving at its end
# (docs/log/2026-12-23-speck.md). The same graph, data, recipe and seed; only the budget differs.
#   spiking-attitude train --config experiments/configs/speck_study/ann_long.yaml --out runs/speck_study/ann_long
extends: ann.yaml
optim:
  max_steps: 12000
validation:
  every_steps: 2000
run:
  checkpoint_every: 500
