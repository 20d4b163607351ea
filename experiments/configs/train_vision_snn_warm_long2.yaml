# vision_snn, a second 8000-step cycle of the CPU recipe (issue 13, 2026-12-25). From the `vision_snn`
# shipped on 2026-12-24 (experiments/init/vision_snn_2026-12-24.pt, the result of
# train_vision_snn_warm_long.yaml), the same recipe, data, validation flights and length again: that
# run's validation loss was still falling at its end (0.0345 at step 7200, 0.0333 at 7800), and a warm
# restart of the schedule (warm-up to 3e-4, cosine to 5 %) is what took it there from the 2026-12-23
# weights. Selection on the validation flights 1201-1204 only.
#   spiking-attitude train --config experiments/configs/train_vision_snn_warm_long2.yaml --out runs/vision_snn_warm_long2
extends: train_vision_snn_warm_long.yaml
model:
  init: ../init/vision_snn_2026-12-24.pt
