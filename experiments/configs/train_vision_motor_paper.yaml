# VisionMotor: Vision plus the four motor speeds through a fully connected GRU path (452,982 parameters).
# The paper's recipe at the paper's scale, for a GPU (spiking-attitude train --config THIS --out RUN):
# train_vision_paper.yaml (the recipe, the data, batch size and length of training) with this network.
extends: train_vision_paper.yaml
model:
  name: vision_motor
