# train_vision_snn_ship.yaml (the run that made the `vision_snn` shipped on 2026-12-23: from the
# 2026-12-22 estimator, experiments/init/vision_snn_2026-12-22.pt, the warm-start recipe
# recipes/cpu_finetune.yaml for 2400 steps on the 30-minute west-arena pool) with one change: no
# polarity flip (data.flip_polarity 0 instead of the paper's 0.5). Inside one 5 ms frame the direction
# of motion shows in the ON/OFF arrangement at edges (a linear probe reads the rates from it at
# 0.62-0.67 of the mean label without the flip, 0.89-0.93 with it:
# docs/log/2026-12-17-estimators-training.md); the flip negates that cue, so with it the rate must be
# read from the order of events across frames. The ship run's validation curve (every 300 steps,
# docs/log/2026-12-23-recipe.md) is the comparison; selection on the same validation flights.
#   spiking-attitude train --config experiments/configs/train_vision_snn_noflip.yaml --out runs/vision_snn_noflip
extends: train_vision_snn_ship.yaml
data:
  flip_polarity: 0.0
