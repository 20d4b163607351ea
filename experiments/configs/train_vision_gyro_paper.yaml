# VisionGyro: Vision plus the gyro rates p, q, r through a fully connected GRU path (452,918 parameters).
# The paper's recipe at the paper's scale, for a GPU (spiking-attitude train --config THIS --out RUN):
# train_vision_paper.yaml (the recipe, the data, batch size and length of training) with this network.
extends: train_vision_paper.yaml
model:
  name: vision_gyro
