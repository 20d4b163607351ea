# vision_snn from scratch with standardised outputs (issue 13's first listed change, 2026-12-24).
# recipes/cpu.yaml (warm-up over 300 steps to 3e-4, cosine to 5 %, clipping at 1) with
# model.options.output_scaling standardised: the network predicts z-scores of the training labels,
# the labels' mean and standard deviation are stored in the checkpoint and applied inside the model,
# so every consumer still gets rad and rad/s. From scratch, because standardised weights cannot be
# warm-started from weights trained without it. On 2026-12-22 this was stopped at 600 steps, still at
# the mean label (docs/log/2026-12-22-recipe.md); the 2026-12-18 `schedule` row needed about 9600
# steps to learn from scratch; this run gets 8000, what one core of a 2-core AMD EPYC with
# AVX512-BF16 trains in about an hour beside the warm-start run (run.amp: auto chooses bfloat16;
# 0.45 s per step measured), so it tests whether standardised outputs learn sooner. It is
# train_vision_snn_warm_long.yaml without the initial weights and with standardised outputs: the same
# data, validation flights, budget and run settings; selection on the validation flights.
#   spiking-attitude train --config experiments/configs/train_vision_snn_scratch_std.yaml --out runs/vision_snn_scratch_std
extends: train_vision_snn_warm_long.yaml
model:
  options:
    output_scaling: standardised
  init: null
