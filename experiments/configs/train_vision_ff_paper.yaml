# VisionFF: the memory replaced by a feedforward conv block (240,374 parameters).
# The paper's recipe at the paper's scale, for a GPU (spiking-attitude train --config THIS --out RUN):
# train_vision_paper.yaml (the recipe, the data, batch size and length of training) with this network.
extends: train_vision_paper.yaml
model:
  name: vision_ff
