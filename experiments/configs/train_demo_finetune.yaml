# The demo's default training config (spiking-attitude demo --out DIR): the shipped `vision` estimator
# fine-tuned on the demo's flights.
#
# train_demo.yaml (the CPU recipe at the demo's scale) except that training starts from the shipped
# weights (model.init; a fresh Adam at step 0), at a peak learning rate of
# 1e-4 (a third of the recipe's, as a fine-tune of weights that already fit). The demo evaluates the
# starting weights on the test flight first, so its summary shows what these 300 steps add (measured
# figures: docs/results.md).
extends: train_demo.yaml
model:
  init: vision
optim:
  lr: 1.0e-4
