# vision_snn, a third 8000-step cycle of the CPU recipe (issue 13, 2026-12-25). From the `vision_snn`
# shipped on 2026-12-25 (experiments/init/vision_snn_2026-12-25.pt, the result of
# train_vision_snn_warm_long2.yaml), the same recipe, data, validation flights and length again: the
# second cycle's validation loss was still falling at its end (best 0.0203 at its last step, 8000),
# as the first cycle's was. Selection on the validation flights 1201-1204 only.
#   spiking-attitude train --config experiments/configs/train_vision_snn_warm_long3.yaml --out runs/vision_snn_warm_long3
extends: train_vision_snn_warm_long.yaml
model:
  init: ../init/vision_snn_2026-12-25.pt
