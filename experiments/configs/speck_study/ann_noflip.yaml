# ann.yaml without the polarity-flip augmentation (data.flip_polarity 0 instead of 0.5): the one
# change, at ann.yaml's budget (3000 steps, the same schedule, data and seed). speck_ann sees one 5 ms
# frame per step and has no memory before the host's linear readout filter, so it cannot read the
# direction of motion from the order of events across frames; inside one frame the direction shows
# in the ON/OFF arrangement at edges (a linear probe reads the rates from it at 0.62-0.67 of the mean
# label, docs/log/2026-12-17-estimators-training.md), and the paper's flip (ON and OFF swapped, labels
# kept) negates exactly that cue. ann.yaml's rate stayed at the mean label (validation 0.995 at 3000
# steps, 1.000 at 12000 in ann_long.yaml), so this asks whether the flip is why.
#   spiking-attitude train --config experiments/configs/speck_study/ann_noflip.yaml --out runs/speck_study/ann_noflip
extends: ann.yaml
data:
  flip_polarity: 0.0
