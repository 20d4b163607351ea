"""``speck_hybrid``: a spiking encoder on SynSense Speck, vision_snn's memory and head on the host.

The split the authors' group flew (Singh, Ou, Hagenaars, de Croon, ICRA 2026): the convolutional
encoder runs on the chip, the recurrent memory, the decoder and the predictor on the companion
computer, which reads the chip's output spikes::

    host     frame (B, 2, H, W) raw ON/OFF counts -> sum pooling -> centre crop of the width to 128
             -> zero rows top and bottom -> (2, 128, 128)                        ``input_map``
    chip     e0  conv 2->16  k5 s2 p2 -> IF (64x64) -> sum pool 2 -> 32x32      core 0-2
             e1  conv 16->32 k5 s1 p2 -> IF (32x32) -> sum pool 2 -> 16x16      core 0-2
             e2  conv 32->64 k3 s1 p1 -> IF (16x16): 64 channels of spike counts  core 3-4
    host     memory    recurrent conv LIF 64->64 k3 (vision_snn's M)             ``memory``
             decoder   conv 64->32 k3 s2 + ELU, conv 32->2 k3 + ELU (8x8)        ``decoder``
             predictor flatten 128 -> 48 + ELU -> 4                              ``predictor``

Design choices:
- **Where the cut is.** The chip has no recurrent connections (sinabs' mapper rejects self-edges)
  and no gated or leaky state, so the memory cannot go on it; the encoder is the part that sees
  every event (its first layer alone is most of the synaptic operations), so it is the part worth
  running event-driven. The chip sends the last encoder layer's spikes out as events; the host
  runs a small dense network on a 64x16x16 map of counts at 200 Hz.
- **Encoder geometry from the chip's memories, not from vision_snn.** vision_snn's encoder (2->32->64->64,
  k5, stride 2 each) does not fit: its third layer needs 128 Ki kernel words (the largest core has
  64 Ki) and its first 32 channels at 64x64 need 128 Ki neuron words (64 Ki). Here the first layer
  has 16 channels (64 Ki neuron words, a core 0-2), the second downsamples by sum pooling instead of
  a stride (16 Ki kernel words, a core 0-2), the third is k3 into 64 channels (32 Ki kernel words,
  cores 3-4). The overall downsampling is 8, as in vision_snn, so the memory sees the same
  receptive fields per cell; the map is 16x16 (the 128 central columns, with 4 zero rows above
  and below) instead of vision_snn's 20x15 at quarter resolution.
- **Warm start.** The memory, decoder and predictor have vision_snn's shapes (the predictor's input
  is 2x8x8 instead of 2x8x10: the central 8 of its 10 columns are the same cells), so
  ``experiments/speck_hybrid_init.py`` copies them from the shipped vision_snn; the first encoder
  layer copies 16 of vision_snn's 32 first-layer filters (the same kernel, stride and padding), the
  other layers start fresh.
- **Chip neurons as the issue's training practice says** (sinabs; Bonazzi et al. 2024): multi-spike
  IF with subtract reset, membrane floor at minus the threshold (``min_v = -1``), the
  periodic-exponential surrogate (sinabs' pairing for ``MultiSpike``), no bias (a chip bias is a
  drift per clock tick, and it would set the 8-bit scale of the layer), Kaiming weights divided by
  the sum-pooling area in front of the layer (as ``speck``).
- **Raw counts in**, as in ``speck``: the chip integrates events; a weight is what one event adds.
"""

from __future__ import annotations

from collections.abc import Sequence
from typing import NamedTuple

import torch
from torch import Tensor, nn

import neuron_models as nm
from spiking_attitude.errors import InputError
from spiking_attitude.models.blocks import Predictor
from spiking_attitude.models.inputs import frame_size
from spiking_attitude.models.memory import SpikingMemory
from spiking_attitude.models.outputs import output_scaling_module
from spiking_attitude.models.registry import ModelSpec, register
from spiking_attitude.models.speck import (
    CHIP_INPUT_SIZE,
    InputMap,
    build_chip,
    chip_neuron_shapes,
    chip_surrogate,
    run_steps,
)
from spiking_attitude.models.vision import (
    DECODER_LAYERS,
    MEMORY_KERNEL,
    N_OUTPUTS,
    PREDICTOR_HIDDEN,
    conv_stack,
)

MEMORY_LEAK_INIT = 0.0  # vision_snn's: beta = sigmoid(0) = 0.5
READOUTS = ("spikes", "membrane")


class SpeckHybridState(NamedTuple):
    """Chip membranes ``v0..v2`` (B, C, H, W), the host memory's LIF membrane and last spikes."""

    v0: Tensor
    v1: Tensor
    v2: Tensor
    membrane: Tensor
    spikes: Tensor


class HostState(NamedTuple):
    """The host part's state: the memory's LIF membrane and last spikes (B, 64, 16, 16)."""

    membrane: Tensor
    spikes: Tensor


class HostPart(nn.Module):
    """What the companion computer runs: chip spikes (B, 64, h, w) -> memory -> decoder -> predictor.

    It has the estimator interface (``input_shape``, ``initial_state``, ``step``, ``spec``), so
    ``deployment.onnx.export_onnx`` exports it as it is: inputs ``frame`` (the chip's output spike
    counts of one step), ``membrane``, ``spikes``. It shares its modules with the full model.
    """

    aux_size = 0

    def __init__(self, model: SpeckHybridEstimator) -> None:
        super().__init__()
        self.memory = model.memory
        self.decoder = model.decoder
        self.predictor = model.predictor
        self.output_scaling = model.output_scaling
        self.input_shape = model.chip_output_shape
        self.spec = ModelSpec(f"{model.spec.name}.host", dict(model.spec.options))

    def initial_state(
        self, batch_size: int, device: torch.device | str | None = None, dtype: torch.dtype | None = None
    ) -> HostState:
        ref = self.predictor.output.weight
        _, h, w = self.input_shape
        state = self.memory.initial_state(
            batch_size, h, w, device=ref.device if device is None else device, dtype=dtype or ref.dtype
        )
        return HostState(*state)

    def step(self, spikes: Tensor, state: tuple, aux: Tensor | None = None) -> tuple[Tensor, HostState]:
        y, memory_state = self.memory(spikes, tuple(state))
        estimate = self.predictor(self.decoder(y).flatten(1))
        if self.output_scaling is not None:
            estimate = self.output_scaling(estimate)
        return estimate, HostState(*memory_state)


class SpeckHybridEstimator(nn.Module):
    """Frames -> host input map -> three ConvIF layers (the chip) -> host memory, decoder, predictor."""

    host_modules: tuple[str, ...] = ("input_map", "memory", "decoder", "predictor", "output_scaling")
    """Submodules that run on the host, not on the chip (``deployment.speck`` skips them)."""

    def __init__(
        self,
        spec: ModelSpec,
        frame_hw: tuple[int, int],
        channels: Sequence[int],
        threshold: float,
        min_v: float | None,
        surrogate: str,
        memory_readout: str,
        output_scaling: str,
    ) -> None:
        super().__init__()
        if len(channels) != 3 or any(not isinstance(c, int) or c < 1 for c in channels):
            raise InputError(None, "speck_hybrid: channels", "three positive ints", repr(tuple(channels)))
        if memory_readout not in READOUTS:
            raise InputError(
                None, "speck_hybrid: memory_readout", f"one of {', '.join(READOUTS)}", repr(memory_readout)
            )
        self.spec = spec
        self.input_shape = (2, *frame_hw)
        self.input_map = InputMap(frame_hw)
        self.chip_input_shape = (2, CHIP_INPUT_SIZE, CHIP_INPUT_SIZE)
        c0, c1, c2 = channels
        table = (  # (name, in, out, kernel, stride, padding, pool)
            ("e0", 2, c0, 5, 2, 2, 2),
            ("e1", c0, c1, 5, 1, 2, 2),
            ("e2", c1, c2, 3, 1, 1, 1),
        )
        options = dict(
            bias=False,
            threshold=threshold,
            learn_threshold=True,
            spike="multi",
            min_v=min_v,
            surrogate=chip_surrogate(surrogate, "speck_hybrid"),
        )
        self.chip = build_chip(table, **options)
        self.neuron_shapes = chip_neuron_shapes(self.chip, self.chip_input_shape[1:])
        self.chip_output_shape = self.neuron_shapes[-1]
        _, h, w = self.chip_output_shape
        self.memory = SpikingMemory(c2, MEMORY_KERNEL, memory_readout, MEMORY_LEAK_INIT)
        decoder_layers = ((DECODER_LAYERS[0][0], c2, *DECODER_LAYERS[0][2:]), *DECODER_LAYERS[1:])
        self.decoder = conv_stack(decoder_layers)
        with torch.no_grad():
            flat = self.decoder(torch.zeros(1, c2, h, w)).numel()
        self.predictor = Predictor(flat, PREDICTOR_HIDDEN, N_OUTPUTS)
        self.output_scaling = output_scaling_module(output_scaling, "speck_hybrid")

    @property
    def name(self) -> str:
        return self.spec.name

    @property
    def aux_size(self) -> int:
        return 0

    @property
    def State(self) -> type[SpeckHybridState]:
        return SpeckHybridState

    def host_part(self) -> HostPart:
        """The off-chip part as a model of its own (for ONNX export), sharing this model's weights."""
        return HostPart(self)

    def initial_state(
        self, batch_size: int, device: torch.device | str | None = None, dtype: torch.dtype | None = None
    ) -> SpeckHybridState:
        """Membranes at rest, the memory empty."""
        if not isinstance(batch_size, int) or isinstance(batch_size, bool) or batch_size < 1:
            raise InputError(self.name, "batch_size", "a positive int", repr(batch_size))
        ref = self.predictor.output.weight
        device = ref.device if device is None else device
        dtype = ref.dtype if dtype is None else dtype
        membranes = [
            torch.zeros(batch_size, *shape, device=device, dtype=dtype) for shape in self.neuron_shapes
        ]
        _, h, w = self.chip_output_shape
        memory = self.memory.initial_state(batch_size, h, w, device=device, dtype=dtype)
        return SpeckHybridState(*membranes, *memory)

    def chip_step(self, x: Tensor, membranes: Sequence[Tensor]) -> tuple[Tensor, list[Tensor]]:
        """The on-chip part: mapped input (B, 2, 128, 128) -> output spike counts (B, 64, 16, 16)."""
        new = []
        for layer, v in zip(self.chip, membranes):
            x, state = layer(x, nm.IFState(v))
            new.append(state.v)
        return x, new

    def step(self, frame: Tensor, state: tuple, aux: Tensor | None = None) -> tuple[Tensor, SpeckHybridState]:
        """One frame (B, 2, H, W) of raw counts -> estimate (B, 4) and the next state."""
        if not isinstance(frame, Tensor) or frame.dim() != 4 or tuple(frame.shape[1:]) != self.input_shape:
            found = str(tuple(frame.shape)) if isinstance(frame, Tensor) else type(frame).__name__
            raise InputError(self.name, "frame", f"shape (B, {', '.join(map(str, self.input_shape))})", found)
        if aux is not None:
            raise InputError(self.name, "aux", "no auxiliary input (this model takes none)")
        if not isinstance(state, tuple) or len(state) != len(SpeckHybridState._fields):
            raise InputError(
                self.name, "state", f"a SpeckHybridState{SpeckHybridState._fields} (initial_state)"
            )
        x = self.input_map(frame.to(self.predictor.output.weight.dtype))
        spikes, membranes = self.chip_step(x, state[:3])
        y, memory_state = self.memory(spikes, tuple(state[3:5]))
        estimate = self.predictor(self.decoder(y).flatten(1))
        if self.output_scaling is not None:
            estimate = self.output_scaling(estimate)
        return estimate, SpeckHybridState(*membranes, *memory_state)

    def forward(
        self, frames: Tensor, state: tuple, aux: Tensor | None = None
    ) -> tuple[Tensor, SpeckHybridState]:
        """A sequence (T, B, 2, H, W) -> estimates (T, B, 4) and the final state; equals T steps."""
        return run_steps(self, frames, state, aux)

    def extra_repr(self) -> str:
        return (
            f"name={self.name!r}, input_shape={self.input_shape}, chip_output_shape={self.chip_output_shape}"
        )


@register("speck_hybrid")
def speck_hybrid(
    resolution: str = "quarter",
    crop: Sequence[int] | None = None,
    channels: Sequence[int] = (16, 32, 64),
    threshold: float = 1.0,
    min_v: float | None = -1.0,
    surrogate: str = "periodic_exponential",
    memory_readout: str = "spikes",
    output_scaling: str = "none",
) -> SpeckHybridEstimator:
    """Speck encoder (three ConvIF cores) + vision_snn's LIF memory, decoder and predictor on the host."""
    width, height = frame_size(resolution, crop, "speck_hybrid")
    spec = ModelSpec(
        "speck_hybrid",
        {
            "resolution": resolution,
            "crop": None if crop is None else tuple(crop),
            "channels": tuple(channels),
            "threshold": threshold,
            "min_v": min_v,
            "surrogate": surrogate,
            "memory_readout": memory_readout,
            "output_scaling": output_scaling,
        },
    )
    return SpeckHybridEstimator(
        spec, (height, width), tuple(channels), threshold, min_v, surrogate, memory_readout, output_scaling
    )
