"""Spiking neurons with surrogate gradients and explicit state. Imports nothing else of ours.

Layers (state passed in and returned, never stored on the module):

- ``LIF(channels, ...)``: leaky integrate-and-fire neurons, per-channel learnable leak (sigmoid or
  beta) and positive threshold; zero or subtract reset, delayed or immediate, detached or not.
- ``RecurrentConvLIF(in_channels, out_channels, kernel_size=3, ...)``: ``ff(x) + rec(z[t-1])`` ->
  ``LIF``; ``backend="native" | "snntorch" | "norse"``.
- ``BinaryActivation(channels, ...)``: stateless ``H(x - threshold)``, learnable threshold.
- ``IF(channels, ...)`` and ``ConvIF(in_channels, out_channels, kernel_size, ...)``: the Speck
  neuron (no leak, multi-spike, subtract reset) and ``Conv2d -> IF -> sum pooling``.

Submodules: ``functional`` (pure step functions and typed state: ``lif_step``, ``if_step``,
``threshold_step``, ``LIFState``, ``IFState``, ``LIFParameters``, ``LIFConfig``, ``IFConfig``),
``surrogates`` (``ArcTan``, ``FastSigmoid``, ``SuperSpike``, ``Triangle``, ``StraightThrough``,
``Exponential``), ``backends`` (peer engines), ``nir_graph`` (``to_nir`` / ``from_nir``; nir is
imported when called, extra ``nir``).
"""

from . import backends, functional, nir_graph, surrogates
from .functional import IFConfig, IFState, LIFConfig, LIFParameters, LIFState
from .layers import IF, LIF, BinaryActivation, ConvIF, sum_pool2d
from .nir_graph import from_nir, to_nir
from .recurrent import RecurrentConvLIF
from .surrogates import (
    ArcTan,
    Exponential,
    FastSigmoid,
    PeriodicExponential,
    StraightThrough,
    SuperSpike,
    Surrogate,
    Triangle,
)

__all__ = [
    "IF",
    "LIF",
    "ArcTan",
    "BinaryActivation",
    "ConvIF",
    "Exponential",
    "FastSigmoid",
    "IFConfig",
    "IFState",
    "LIFConfig",
    "LIFParameters",
    "LIFState",
    "PeriodicExponential",
    "RecurrentConvLIF",
    "StraightThrough",
    "SuperSpike",
    "Surrogate",
    "Triangle",
    "backends",
    "from_nir",
    "functional",
    "nir_graph",
    "sum_pool2d",
    "surrogates",
    "to_nir",
]
