"""Building blocks of the estimators: conv + ELU, ConvGRU cell, fully connected GRU path, predictor.

Every block is a small ``nn.Module`` whose recurrent ones take their state explicitly
(``forward(x, hidden) -> hidden``) instead of keeping it in buffers, so a model's state is a flat
tuple of tensors that the caller owns (streaming, truncated BPTT, ONNX export with the state as
explicit inputs and outputs).

Design choices:
- ELU everywhere except inside the GRU (sigmoid gates, tanh candidate) and at the output, as in the
  paper. The GRU output goes to the next layer without an extra activation (it is already bounded by
  the tanh), as in the authors' event_flow ConvGRU.
- The GRU gates are computed from ``concat(input, hidden)`` with one bias per gate, the formulation of
  the authors' ConvGRU (event_flow, itself after Ballas et al.): 3 gates x (2C * C * k*k + C)
  parameters, which is what makes the paper's counts (221,376 for the 64->64 k3 ConvGRU, 24,768 for
  the 64-unit fully connected GRU). ``torch.nn.GRU`` keeps two biases per gate (+192 parameters) and
  would miss the paper's 452,982.
- Reset and update gates are one fused convolution (128 output channels, split afterwards), so a
  step runs two convolutions instead of three.
- **Initialisation preserves the signal** (:func:`init_signal_preserving`). PyTorch's default
  (Kaiming-uniform with ``a = sqrt(5)``, a gain of 1/sqrt(3)) shrinks the variance of every layer
  threefold; through the nine layers of ``vision`` on 5 ms arena frames the part of the output that
  depends on the input was 2e-4 of the output (std over time 0.0002 rad next to a bias of 0.07),
  so a network starts as a constant and Adam needed more than a thousand steps to grow the weights
  before it got past the mean-label predictor (measured, ``experiments/check_learnability.py``).
  Normal weights with standard deviation ``gain / sqrt(fan_in)``, the ELU gain ``sqrt(2)`` (about
  He's, since ELU is the identity for positive inputs) in front of an ELU, the unit gain into the
  GRU's gates and candidate, zero biases, keep the input-dependent part at 0.1-0.2 in every layer;
  the output layer starts at a tenth of that (``OUTPUT_GAIN``), so the first estimates are close to
  zero, the labels' centre, and the early loss is not dominated by a random offset.
"""

from __future__ import annotations

import math

import torch
import torch.nn.functional as F
from torch import Tensor, nn

ELU_GAIN = math.sqrt(2.0)
"""Weight gain in front of an ELU (identity for positive inputs, bounded below: He's gain)."""
GRU_GAIN = 1.0
"""Weight gain into the GRU's sigmoid gates and tanh candidate (both near-linear around zero)."""
OUTPUT_GAIN = 0.1
"""Weight gain of the output layer: first estimates near zero (see the module docstring)."""


def init_signal_preserving(layer: nn.Conv2d | nn.Linear, gain: float) -> None:
    """Normal weights of std ``gain / sqrt(fan_in)`` and zero bias (module docstring: why)."""
    fan_in = layer.weight[0].numel()
    with torch.no_grad():
        layer.weight.normal_(0.0, gain / math.sqrt(fan_in))
        if layer.bias is not None:
            layer.bias.zero_()


def same_padding(kernel_size: int) -> int:
    """Zero padding that keeps ``ceil(n / stride)`` outputs for an odd kernel ("same" padding)."""
    if kernel_size % 2 != 1:
        raise ValueError(f"kernel_size must be odd for same padding, got {kernel_size}")
    return kernel_size // 2


def conv_output_size(size: int, kernel_size: int, stride: int) -> int:
    """Output length of a same-padded convolution: ``floor((n + 2p - k) / s) + 1 = ceil(n / s)``."""
    padding = same_padding(kernel_size)
    return (size + 2 * padding - kernel_size) // stride + 1


class ConvELU(nn.Module):
    """Same-padded ``Conv2d`` followed by ELU."""

    def __init__(self, in_channels: int, out_channels: int, kernel_size: int, stride: int = 1) -> None:
        super().__init__()
        self.conv = nn.Conv2d(
            in_channels, out_channels, kernel_size, stride=stride, padding=same_padding(kernel_size)
        )
        init_signal_preserving(self.conv, ELU_GAIN)

    @property
    def stride(self) -> int:
        return self.conv.stride[0]

    @property
    def kernel_size(self) -> int:
        return self.conv.kernel_size[0]

    def forward(self, x: Tensor) -> Tensor:
        return F.elu(self.conv(x))


class ConvGRUCell(nn.Module):
    """Convolutional GRU cell with the state passed in and returned.

    ``z, r = sigmoid(W_zr * [x, h]); n = tanh(W_n * [x, r h]); h' = (1 - z) h + z n``, where ``*`` is a
    same-padded convolution. Parameters: ``3 * (2C * C * k^2 + C)`` for input and hidden of C channels.
    """

    def __init__(self, input_channels: int, hidden_channels: int, kernel_size: int = 3) -> None:
        super().__init__()
        self.input_channels = input_channels
        self.hidden_channels = hidden_channels
        padding = same_padding(kernel_size)
        stacked = input_channels + hidden_channels
        self.gates = nn.Conv2d(stacked, 2 * hidden_channels, kernel_size, padding=padding)
        self.candidate = nn.Conv2d(stacked, hidden_channels, kernel_size, padding=padding)
        init_signal_preserving(self.gates, GRU_GAIN)
        init_signal_preserving(self.candidate, GRU_GAIN)

    @property
    def kernel_size(self) -> int:
        return self.gates.kernel_size[0]

    def initial_hidden(
        self,
        batch_size: int,
        height: int,
        width: int,
        device: torch.device | str | None = None,
        dtype: torch.dtype | None = None,
    ) -> Tensor:
        return torch.zeros(batch_size, self.hidden_channels, height, width, device=device, dtype=dtype)

    def forward(self, x: Tensor, hidden: Tensor) -> Tensor:
        gates = torch.sigmoid(self.gates(torch.cat((x, hidden), dim=1)))
        update, reset = gates.chunk(2, dim=1)
        candidate = torch.tanh(self.candidate(torch.cat((x, reset * hidden), dim=1)))
        return hidden + update * (candidate - hidden)


class LinearGRUCell(nn.Module):
    """Fully connected GRU cell, the same formulation as :class:`ConvGRUCell` with linear maps.

    Parameters: ``3 * ((n_in + n_hidden) * n_hidden + n_hidden)``; 24,768 for 64 -> 64.
    """

    def __init__(self, input_size: int, hidden_size: int) -> None:
        super().__init__()
        self.input_size = input_size
        self.hidden_size = hidden_size
        stacked = input_size + hidden_size
        self.gates = nn.Linear(stacked, 2 * hidden_size)
        self.candidate = nn.Linear(stacked, hidden_size)
        init_signal_preserving(self.gates, GRU_GAIN)
        init_signal_preserving(self.candidate, GRU_GAIN)

    def initial_hidden(
        self, batch_size: int, device: torch.device | str | None = None, dtype: torch.dtype | None = None
    ) -> Tensor:
        return torch.zeros(batch_size, self.hidden_size, device=device, dtype=dtype)

    def forward(self, x: Tensor, hidden: Tensor) -> Tensor:
        gates = torch.sigmoid(self.gates(torch.cat((x, hidden), dim=1)))
        update, reset = gates.chunk(2, dim=1)
        candidate = torch.tanh(self.candidate(torch.cat((x, reset * hidden), dim=1)))
        return hidden + update * (candidate - hidden)


class AuxiliaryPath(nn.Module):
    """Auxiliary inputs (motor speeds, gyro rates): ``linear n -> 64 -> ELU -> GRU(64)``.

    Its hidden state is concatenated with the flattened decoder output in the predictor's first layer.
    """

    def __init__(self, input_size: int, hidden_size: int = 64) -> None:
        super().__init__()
        self.input_size = input_size
        self.embed = nn.Linear(input_size, hidden_size)
        init_signal_preserving(self.embed, ELU_GAIN)
        self.memory = LinearGRUCell(hidden_size, hidden_size)

    @property
    def hidden_size(self) -> int:
        return self.memory.hidden_size

    def initial_hidden(
        self, batch_size: int, device: torch.device | str | None = None, dtype: torch.dtype | None = None
    ) -> Tensor:
        return self.memory.initial_hidden(batch_size, device=device, dtype=dtype)

    def forward(self, aux: Tensor, hidden: Tensor) -> Tensor:
        return self.memory(F.elu(self.embed(aux)), hidden)


class Predictor(nn.Module):
    """``flatten -> linear -> ELU -> linear -> 4`` (no activation at the output)."""

    def __init__(self, in_features: int, hidden_features: int = 48, out_features: int = 4) -> None:
        super().__init__()
        self.hidden = nn.Linear(in_features, hidden_features)
        self.output = nn.Linear(hidden_features, out_features)
        init_signal_preserving(self.hidden, ELU_GAIN)
        init_signal_preserving(self.output, OUTPUT_GAIN)

    @property
    def in_features(self) -> int:
        return self.hidden.in_features

    def forward(self, features: Tensor) -> Tensor:
        return self.output(F.elu(self.hidden(features)))
