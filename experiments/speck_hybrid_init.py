"""Warm-start weights for ``speck_hybrid`` from a trained ``vision_snn`` (by default the shipped one).

    python experiments/speck_hybrid_init.py --out runs/init/speck_hybrid_from_vision_snn.pt

writes a checkpoint of ``speck_hybrid`` (the options given, defaults otherwise) whose

- memory (recurrent conv LIF), decoder and predictor output layer are vision_snn's, unchanged;
- predictor hidden layer keeps vision_snn's weights of the decoder cells both models share: its
  input is 2x8x10 there and 2x8x8 here (the central 128 of 160 columns), so columns 1..8 of each row;
- first chip layer ``e0`` takes 16 of vision_snn's 32 first-layer filters (same kernel 5, stride 2,
  padding 2), those with the largest outgoing weights into vision_snn's second layer, each scaled
  by ``log(2) / threshold``: vision_snn sees ``log1p`` counts (one event is 0.69) against a
  per-channel threshold, the chip neuron raw counts against the layer's threshold of 1;
- other chip layers (e1, e2) keep the builder's initialisation (their shapes differ from
  vision_snn's, which does not fit the chip: see ``spiking_attitude/models/speck_hybrid.py``).

``spiking-attitude train`` starts from it through ``model.init`` (a checkpoint of the same variant and
options). The record names the source checkpoint and its SHA-256.
"""

from __future__ import annotations

import argparse
import math
import sys

import torch

from spiking_attitude import models
from spiking_attitude.errors import InputError
from spiking_attitude.provenance import provenance
from spiking_attitude.train.checkpoint import origin, read_checkpoint, save_checkpoint

SHARED_PREFIXES = ("memory.", "decoder.", "predictor.output.", "predictor.hidden.bias")


def warm_start(hybrid: torch.nn.Module, source: dict) -> dict[str, str]:
    """Copy what fits from a vision_snn state dict into ``hybrid``; returns {parameter: how}."""
    given = source["state_dict"]
    own = hybrid.state_dict()
    how: dict[str, str] = {}
    with torch.no_grad():
        for name in own:
            if name.startswith(SHARED_PREFIXES) and name in given and given[name].shape == own[name].shape:
                own[name].copy_(given[name])
                how[name] = "copied"
        hidden = given["predictor.hidden.weight"]  # (48, 2*8*10) in vision_snn
        target = own["predictor.hidden.weight"]  # (48, 2*8*8)
        channels = hybrid.decoder[-1].conv.out_channels
        rows = round(math.sqrt(target.shape[1] // channels))
        src_cols = hidden.shape[1] // (channels * rows)
        if channels * rows * rows == target.shape[1] and channels * rows * src_cols == hidden.shape[1]:
            start = (src_cols - rows) // 2
            picked = hidden.reshape(-1, channels, rows, src_cols)[..., start : start + rows]
            target.copy_(picked.reshape(target.shape))
            how["predictor.hidden.weight"] = f"columns {start}..{start + rows - 1} of {src_cols}"
        w1, thr1 = given["encoder.e1.conv.weight"], given["encoder.e1.spike.threshold"]
        e0 = own["chip.e0.conv.weight"]
        if w1.shape[1:] == e0.shape[1:]:
            importance = given["encoder.e2.conv.weight"].abs().sum(dim=(0, 2, 3))
            keep = importance.argsort(descending=True)[: e0.shape[0]].sort().values
            scale = math.log(2.0) / thr1[keep].clamp_min(1e-3)
            e0.copy_(w1[keep] * scale[:, None, None, None])
            how["chip.e0.conv.weight"] = f"vision_snn e1 filters {keep.tolist()} x log(2)/threshold"
    hybrid.load_state_dict(own)
    return how


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--source", default="vision_snn", help="vision_snn checkpoint or pretrained name")
    parser.add_argument("--out", required=True, help="checkpoint to write")
    parser.add_argument("--seed", type=int, default=0, help="seed of the fresh chip layers")
    args = parser.parse_args(argv)
    try:
        source = read_checkpoint(args.source)
        if source["model"]["name"] != "vision_snn":
            raise InputError(args.source, "model.name", "a vision_snn checkpoint", source["model"]["name"])
        options = dict(source["model"].get("options") or {})
        torch.manual_seed(args.seed)
        hybrid = models.build(
            "speck_hybrid",
            resolution=options.get("resolution", "quarter"),
            crop=options.get("crop"),
            memory_readout=options.get("memory_readout", "spikes"),
        )
    except InputError as error:
        print(f"error: {error}", file=sys.stderr)
        return 2
    how = warm_start(hybrid, source)
    prov = dict(provenance())
    prov["init"] = origin(source, name=args.source)
    prov["warm_start"] = how
    save_checkpoint(args.out, hybrid, progress={"step": 0}, provenance=prov, data=source.get("data"))
    for name, what in how.items():
        print(f"{name}: {what}")
    print(f"wrote {args.out}")
    return 0


if __name__ == "__main__":
    sys.exit(main())
