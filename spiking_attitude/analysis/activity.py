"""Record what a network does over a sequence: spikes per neuron, and what every layer is fed.

``ActivityRecorder`` attaches forward hooks while a model runs (any model of the repository's
interface; nothing in the model changes):

- on every ``nn.Conv2d`` and ``nn.Linear``: the input's size, its non-zero and near-zero shares,
  whether it holds only non-negative integers (event counts, spikes: then its synaptic operations are
  counted), its synaptic operations or sparse MACs (``operations.py``) and the layer's dense MACs;
- on ``neuron_models.RecurrentConvLIF`` blocks (whose ``ff(x) + rec(z)`` may be one concatenated
  convolution, called through ``block.synaptic_current``): the same for ``ff`` on ``x`` and ``rec``
  on the previous spikes ``z``;
- on the ``neuron_models`` neuron layers (``IF``, ``LIF``, ``BinaryActivation``): the spikes of every
  neuron, summed over time and batch.

Design choices:
- Counts are accumulated per step (sums, not stored tensors), so a long sequence costs no memory.
- A layer's input is "counts" only if every value of every step was a non-negative integer: one
  graded value (an ELU output, a log1p-normalised frame) makes it "graded", and it is then charged
  dense MACs in the energy table, never synaptic operations.
"""

from __future__ import annotations

from collections.abc import Callable
from dataclasses import dataclass, field

import torch
from torch import Tensor, nn

from spiking_attitude.analysis.operations import (
    conv_dense_macs,
    conv_fanout_map,
    linear_dense_macs,
    weighted_fanout,
)

NEAR_ZERO = 1e-2
"""``|x| < NEAR_ZERO`` counts as near zero (ELU outputs are rarely exactly zero)."""


@dataclass
class LayerRecord:
    """Accumulated statistics of one synaptic layer (a convolution or a linear map)."""

    name: str
    kind: str
    dense_macs: int = 0
    """Per sample and step."""
    steps: int = 0
    samples: int = 0
    input_elements: int = 0
    nonzero: int = 0
    near_zero: int = 0
    input_sum: float = 0.0
    synops: float = 0.0
    sparse_macs: float = 0.0
    counts_only: bool = True

    def add(self, x: Tensor, dense_macs: int, weigh: Callable[[Tensor], float] | None) -> None:
        """One step's input ``x``; ``weigh(per_position)`` turns per-position sums into operations.

        ``per_position`` is ``x`` summed over batch and channels (convolutions: (H, W)) or over the
        batch (linear layers: (features,)); ``weigh`` multiplies it by the fan-out. ``None``: count
        the dense MACs only.
        """
        x = x.detach()
        self.dense_macs = dense_macs
        self.steps += 1
        self.samples = x.shape[0]
        if weigh is None:
            return
        dims = (0, 1) if x.dim() == 4 else (0,)
        nonzero = torch.count_nonzero(x, dim=dims)
        self.input_elements += x.numel()
        self.nonzero += int(nonzero.sum())
        self.near_zero += x.numel() - int(torch.count_nonzero(x.abs() >= NEAR_ZERO))
        self.sparse_macs += weigh(nonzero)
        if self.counts_only and (bool((x < 0).any()) or not bool((x == torch.round(x)).all())):
            self.counts_only = False
        if self.counts_only:
            per_position = x.sum(dim=dims, dtype=torch.float32)  # exact for counts below 2^24
            self.input_sum += float(per_position.sum())
            self.synops += weigh(per_position)

    @property
    def input_kind(self) -> str:
        return "counts" if self.counts_only else "graded"

    def summary(self) -> dict:
        per = max(self.steps * self.samples, 1)
        return {
            "layer": self.name,
            "kind": self.kind,
            "input": self.input_kind,
            "input_nonzero_share": self.nonzero / max(self.input_elements, 1),
            "input_near_zero_share": self.near_zero / max(self.input_elements, 1),
            "input_events_per_step": self.input_sum / per if self.counts_only else None,
            "dense_macs_per_step": self.dense_macs,
            "synops_per_step": self.synops / per if self.counts_only else None,
            "sparse_macs_per_step": self.sparse_macs / per,
        }


@dataclass
class NeuronRecord:
    """Spikes of one neuron layer, per neuron, summed over time and batch."""

    name: str
    kind: str
    spike_sum: Tensor | None = None
    steps: int = 0
    samples: int = 0
    max_count: float = 0.0
    min_v: float | None = None  # the membrane's lower bound (IF neurons with one, e.g. Speck's)
    at_min_v_sum: float = 0.0  # share of membranes at the lower bound, summed over steps

    def add(self, spikes: Tensor, membrane: Tensor | None = None) -> None:
        spikes = spikes.detach().to(torch.float64)
        total = spikes.sum(0)
        self.spike_sum = total if self.spike_sum is None else self.spike_sum + total
        self.steps += 1
        self.samples = spikes.shape[0]
        self.max_count = max(self.max_count, float(spikes.max()))
        if membrane is not None and self.min_v is not None:
            self.at_min_v_sum += float((membrane.detach() <= self.min_v).to(torch.float64).mean())

    def at_min_v_share(self) -> float | None:
        """Mean share of membranes held at the lower bound: there the surrogate gradient vanishes and
        only a large input makes the neuron fire again (a "dead" neuron on Speck)."""
        return None if self.min_v is None else self.at_min_v_sum / max(self.steps, 1)

    def rates(self) -> Tensor:
        """Spikes per neuron per step (flattened)."""
        return (self.spike_sum / max(self.steps * self.samples, 1)).flatten()


@dataclass
class Activity:
    layers: list[LayerRecord] = field(default_factory=list)
    neurons: list[NeuronRecord] = field(default_factory=list)


def _neuron_kind(module: nn.Module) -> str | None:
    import neuron_models as nm

    if isinstance(module, nm.IF):
        return "if"
    if isinstance(module, nm.LIF):
        return "lif"
    if isinstance(module, nm.BinaryActivation):
        return "binary"
    return None


def _lower_bound(module: nn.Module) -> float | None:
    config = getattr(module, "config", None)
    min_v = getattr(config, "min_v", None)
    return None if min_v is None else float(min_v)


class ActivityRecorder:
    """Context manager recording :class:`Activity` of ``model`` while it runs inside the block."""

    def __init__(self, model: nn.Module, statistics: bool = True) -> None:
        self.model = model
        self.statistics = statistics
        self.activity = Activity()
        self._handles: list = []
        self._wrapped: list[nn.Module] = []
        self._fanout: dict[tuple, Tensor] = {}

    def _fanout_map(self, conv: nn.Conv2d, hw: tuple[int, int]) -> Tensor:
        key = (id(conv), hw)
        if key not in self._fanout:
            self._fanout[key] = conv_fanout_map(conv, hw)
        return self._fanout[key]

    def _record_conv(self, record: LayerRecord, conv: nn.Conv2d, x: Tensor, out_hw: tuple[int, int]) -> None:
        if not self.statistics:
            record.add(x, conv_dense_macs(conv, out_hw), None)
            return
        fanout = self._fanout_map(conv, (x.shape[-2], x.shape[-1]))
        record.add(
            x, conv_dense_macs(conv, out_hw), lambda per_pixel: weighted_fanout(per_pixel, conv, fanout)
        )

    def __enter__(self) -> Activity:
        import neuron_models as nm

        records: dict[str, LayerRecord] = {}

        def layer(name: str, kind: str) -> LayerRecord:
            if name not in records:
                records[name] = LayerRecord(name, kind)
                self.activity.layers.append(records[name])
            return records[name]

        blocks = [m for m in self.model.modules() if isinstance(m, nm.RecurrentConvLIF)]
        block_convs = {id(m.ff) for m in blocks} | {id(m.rec) for m in blocks}
        for name, module in self.model.named_modules():
            if isinstance(module, nn.Conv2d) and id(module) not in block_convs:

                def conv_hook(mod, args, out, name=name):
                    self._record_conv(layer(name, "conv"), mod, args[0], (out.shape[-2], out.shape[-1]))

                self._handles.append(module.register_forward_hook(conv_hook))
            elif isinstance(module, nn.Linear):

                def linear_hook(mod, args, out, name=name):
                    x = args[0]
                    weigh = (
                        (lambda per_input: float(per_input.sum()) * mod.out_features)
                        if self.statistics
                        else None
                    )
                    layer(name, "linear").add(x, linear_dense_macs(mod), weigh)

                self._handles.append(module.register_forward_hook(linear_hook))
            elif isinstance(module, nm.RecurrentConvLIF):
                self._wrap_synaptic_current(name, module, layer)
            kind = _neuron_kind(module)
            if kind is not None and self.statistics:
                record = NeuronRecord(name, kind, min_v=_lower_bound(module))
                self.activity.neurons.append(record)

                def neuron_hook(mod, args, out, record=record):
                    if isinstance(out, tuple):
                        record.add(out[0], getattr(out[1], "v", None) if len(out) > 1 else None)
                    else:
                        record.add(out)

                self._handles.append(module.register_forward_hook(neuron_hook))
        return self.activity

    def _wrap_synaptic_current(
        self, name: str, block: nn.Module, layer: Callable[[str, str], LayerRecord]
    ) -> None:
        """Record ``ff`` on ``x`` and ``rec`` on ``z`` whenever the block computes ``ff(x) + rec(z)``.

        Models call ``block.synaptic_current`` directly (then the LIF), and the block may compute it as
        one concatenated convolution, so neither a hook on the block nor on its convolutions sees every
        call. The method is shadowed by an instance attribute for the recording and removed on exit.
        """
        original = block.synaptic_current

        def recording(x: Tensor, z: Tensor) -> Tensor:
            current = original(x, z)
            out_hw = (current.shape[-2], current.shape[-1])
            self._record_conv(layer(f"{name}.ff", "conv"), block.ff, x, out_hw)
            self._record_conv(layer(f"{name}.rec", "recurrent conv"), block.rec, z, out_hw)
            return current

        block.synaptic_current = recording
        self._wrapped.append(block)

    def __exit__(self, *exc) -> None:
        for handle in self._handles:
            handle.remove()
        self._handles.clear()
        for block in self._wrapped:
            del block.synaptic_current  # the class's method is visible again
        self._wrapped.clear()
