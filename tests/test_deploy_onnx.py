"""ONNX export of every variant's step: onnxruntime streams what torch streams, within 1e-4, 50 steps."""

from __future__ import annotations

import json
from typing import NamedTuple

import numpy as np
import pytest
import torch

pytest.importorskip("onnx")
pytest.importorskip("onnxruntime")

import onnx

from deployment.onnx.export import export_onnx, io_names
from deployment.onnx.runtime import OnnxStreamingRunner
from deployment.speck.quantize import integer_model
from spiking_attitude import models
from spiking_attitude.errors import InputError

pytestmark = pytest.mark.usefixtures("one_torch_thread")

STEPS = 50


SMALL = {"resolution": "quarter"}  # 160x120 frames keep 50 steps of every variant fast


def _model(name: str) -> torch.nn.Module:
    torch.manual_seed(0)
    model = models.build(name, **SMALL).eval()
    if name in ("speck", "speck_hybrid"):
        # The chip's arithmetic: integer weights, thresholds and inputs, so every membrane is an exact
        # integer in both runtimes. With float weights a last-bit difference between onnxruntime's and
        # torch's convolution sums can move a membrane across k * threshold and change a spike count.
        model = integer_model(model)
    return model


def _stream(model, runner, steps: int, batch: int = 1, rate: float = 0.4):
    generator = torch.Generator().manual_seed(1)
    state, onnx_state = model.initial_state(batch), runner.initial_state(batch)
    worst = 0.0
    estimates = []
    with torch.no_grad():
        for _ in range(steps):
            frame = torch.poisson(torch.full((batch, *model.input_shape), rate), generator=generator)
            aux = torch.rand(batch, model.aux_size, generator=generator) if model.aux_size else None
            estimate, state = model.step(frame, state, aux=aux)
            onnx_estimate, onnx_state = runner.step(frame, onnx_state, aux=aux)
            worst = max(worst, float((estimate - torch.from_numpy(onnx_estimate)).abs().max()))
            for ours, theirs in zip(state, onnx_state):
                worst = max(worst, float((ours - torch.from_numpy(theirs)).abs().max()))
            estimates.append(estimate)
    return worst, torch.stack(estimates)


@pytest.mark.parametrize("name", models.available())
def test_onnxruntime_streams_like_torch(name, tmp_path):
    model = _model(name)
    path = export_onnx(model, tmp_path / f"{name}.onnx")
    runner = OnnxStreamingRunner(path)
    worst, estimates = _stream(model, runner, STEPS)
    assert worst <= 1e-4
    assert float(estimates.std()) > 0  # a constant output would compare trivially


def test_names_order_and_metadata(tmp_path):
    model = _model("vision_gyro")
    path = export_onnx(model, tmp_path / "vision_gyro.onnx")
    proto = onnx.load(str(path))
    inputs = [i.name for i in proto.graph.input]
    outputs = [o.name for o in proto.graph.output]
    assert inputs == ["frame", "aux", "memory", "aux_memory"]
    assert outputs == ["estimate", "next_memory", "next_aux_memory"]
    assert (inputs, outputs) == io_names(model)
    meta = {p.key: json.loads(p.value) for p in proto.metadata_props}
    assert meta["spiking_attitude.inputs"] == inputs and meta["spiking_attitude.outputs"] == outputs
    assert meta["spiking_attitude.model"] == {
        "name": "vision_gyro",
        "options": json.loads(json.dumps(model.spec.options)),
    }
    runner = OnnxStreamingRunner(path)
    for field, array in zip(runner.state_fields, runner.initial_state(2)):
        assert array.shape == tuple(getattr(model.initial_state(2), field).shape)


def test_feedforward_variant_has_no_state(tmp_path):
    path = export_onnx(_model("vision_ff"), tmp_path / "ff.onnx")
    runner = OnnxStreamingRunner(path)
    assert runner.input_names == ["frame"] and runner.output_names == ["estimate"]
    assert runner.initial_state(1) == ()


def test_batch_axis_is_dynamic(tmp_path):
    model = _model("vision")
    runner = OnnxStreamingRunner(export_onnx(model, tmp_path / "vision.onnx"))
    worst, _ = _stream(model, runner, steps=3, batch=3)
    assert worst <= 1e-4


def test_sequence_call_equals_steps(tmp_path):
    model = _model("vision_snn")
    runner = OnnxStreamingRunner(export_onnx(model, tmp_path / "snn.onnx"))
    frames = torch.poisson(
        torch.full((4, 1, *model.input_shape), 0.4), generator=torch.Generator().manual_seed(2)
    )
    estimates, _ = runner(frames, runner.initial_state(1))
    state, steps = runner.initial_state(1), []
    for frame in frames:
        estimate, state = runner.step(frame, state)
        steps.append(estimate)
    np.testing.assert_array_equal(estimates, np.stack(steps))


class NoState(NamedTuple):
    pass


def test_a_failed_export_leaves_no_file(tmp_path):
    class Broken(torch.nn.Module):
        input_shape = (2, 8, 8)
        aux_size = 0

        def __init__(self):
            super().__init__()
            self.conv = torch.nn.Conv2d(2, 4, 3)

        def initial_state(self, batch_size):
            return NoState()

        def step(self, frame, state, aux=None):
            raise RuntimeError("cannot trace this step")

    target = tmp_path / "broken.onnx"
    with pytest.raises(RuntimeError, match="cannot trace"):
        export_onnx(Broken(), target)
    assert list(tmp_path.iterdir()) == []


def test_runner_rejects_wrong_inputs(tmp_path):
    model = _model("vision")
    runner = OnnxStreamingRunner(export_onnx(model, tmp_path / "vision.onnx"))
    with pytest.raises(InputError, match="frame"):
        runner.step(np.zeros((1, 2, 10, 10), dtype=np.float32), runner.initial_state(1))
    with pytest.raises(InputError, match="aux"):
        runner.step(
            np.zeros((1, *model.input_shape), dtype=np.float32), runner.initial_state(1), aux=np.zeros((1, 3))
        )
    not_onnx = tmp_path / "x.onnx"
    not_onnx.write_bytes(b"not a model")
    with pytest.raises(InputError, match=r"x\.onnx"):
        OnnxStreamingRunner(not_onnx)
