"""``spiking-attitude export {onnx,nir,speck} --checkpoint C --out PATH``.

- ``onnx``: one streaming step, state as explicit inputs and outputs (``deployment.onnx``); the file
  is checked against torch in onnxruntime over ``--verify-steps`` steps (0 to skip).
  ``--host-part`` exports only what a split model (``speck_hybrid``) runs off the chip: its input is
  the chip's output spike counts of one step.
- ``nir``: the spiking part of ``speck`` or ``vision_snn`` (``deployment.nir``); other variants have
  none and are refused.
- ``speck``: check every chip limit, assign cores, quantize, write ``PATH/speck_config.json`` and
  ``PATH/memory_report.txt`` (``deployment.speck``). A network the chip cannot run fails with one line
  per violation and exit status 1. ``--data F.h5`` also scores the float and the quantized model
  on that recording (``PATH/quantization_metrics.json``); ``--qat-config F.yaml --qat-steps N``
  fine-tunes with fake quantization first (``PATH/speck_qat.pt``) and exports the fine-tuned model.
  ``--bias-ticks N|auto`` sets the ticks of the chip's leak clock per 5 ms frame (how many times a
  frame the chip adds each bias, ``deployment.speck.quantize``); by default the value the checkpoint
  records (``deployment.speck.bias_ticks``, chosen on validation flights when it was shipped), else 1.

``deployment`` is imported only here, inside ``run``.
"""

from __future__ import annotations

import argparse
import sys


def add_arguments(parser: argparse.ArgumentParser) -> None:
    parser.add_argument("target", choices=("onnx", "nir", "speck"), help="what to export to")
    parser.add_argument("--checkpoint", required=True, help="checkpoint file, or a pretrained name (vision)")
    parser.add_argument("--out", required=True, help="F.onnx, F.nir, or a folder for speck")
    parser.add_argument(
        "--verify-steps",
        type=int,
        default=20,
        help="onnx: steps compared with torch in onnxruntime (0: skip)",
    )
    parser.add_argument(
        "--host-part",
        action="store_true",
        help="onnx: only the off-chip part of a chip/host model (speck_hybrid), fed the chip's spikes",
    )
    parser.add_argument("--data", default=None, help="speck: score float vs quantized on this recording")
    parser.add_argument(
        "--max-frames", type=int, default=2000, help="speck --data: frames scored (default 2000)"
    )
    parser.add_argument(
        "--bias-ticks",
        default=None,
        help="speck: leak-clock ticks per 5 ms frame, a positive integer or auto (default: the "
        "checkpoint's recorded choice, else 1)",
    )
    parser.add_argument("--qat-config", default=None, help="speck: training config for QAT fine-tuning")
    parser.add_argument("--qat-steps", type=int, default=200, help="speck: QAT steps (default 200)")
    parser.add_argument(
        "--qat-lr", type=float, default=None, help="speck: QAT learning rate (default: config's)"
    )


def _verify_onnx(model, path, steps: int) -> float:
    import torch

    from deployment.onnx import OnnxStreamingRunner

    runner = OnnxStreamingRunner(path)
    generator = torch.Generator().manual_seed(0)
    state, onnx_state, worst = model.initial_state(1), runner.initial_state(1), 0.0
    with torch.no_grad():
        for _ in range(steps):
            frame = torch.poisson(torch.full((1, *model.input_shape), 0.3), generator=generator)
            aux = torch.rand(1, model.aux_size, generator=generator) if model.aux_size else None
            estimate, state = model.step(frame, state, aux=aux)
            onnx_estimate, onnx_state = runner.step(frame, onnx_state, aux=aux)
            worst = max(worst, float((estimate - torch.from_numpy(onnx_estimate)).abs().max()))
    return worst


def _onnx(args, model) -> int:
    from deployment.onnx import export_onnx, io_names

    path = export_onnx(model, args.out)
    inputs, outputs = io_names(model)
    print(f"wrote {path}: inputs {', '.join(inputs)}; outputs {', '.join(outputs)}")
    if args.verify_steps > 0:
        worst = _verify_onnx(model, path, args.verify_steps)
        print(f"onnxruntime vs torch over {args.verify_steps} streamed steps: max |difference| {worst:.2e}")
        if worst > 1e-4:
            print(
                "note: spiking variants can differ by a spike where a membrane sits within rounding of a "
                "threshold (the runtimes sum convolutions in different orders)",
                file=sys.stderr,
            )
    return 0


def _nir(args, model) -> int:
    from deployment.nir import NirUnsupported, export_nir
    from spiking_attitude.errors import InputError

    try:
        result = export_nir(model, args.out)
    except NirUnsupported as error:
        raise InputError(
            args.checkpoint, "model", "speck or vision_snn (a spiking part NIR can express)", str(error)
        ) from None
    print(f"wrote {result.path}: {result.exported}")
    for gap in result.not_in_graph:
        print(f"  not in the graph: {gap}")
    return 0


def _speck(args, model, record) -> int:
    from pathlib import Path

    from deployment.files import write_json
    from deployment.speck import SpeckIncompatible, export_speck
    from deployment.speck.qat import before_after, finetune_quantized, quantization_metrics
    from deployment.speck.quantize import QuantizationError, parse_bias_ticks, recorded_bias_ticks
    from spiking_attitude.errors import InputError
    from spiking_attitude.provenance import provenance

    ticks = recorded_bias_ticks(record) if args.bias_ticks is None else parse_bias_ticks(args.bias_ticks)
    qat_model = None
    if args.qat_config is not None:
        qat_model, qat_path = finetune_quantized(
            args.checkpoint, args.qat_config, args.out, args.qat_steps, args.qat_lr
        )
        print(f"fine-tuned with fake quantization for {args.qat_steps} steps: {qat_path}")
    exported = qat_model if qat_model is not None else model
    metrics = None
    if args.data is not None:  # scored first: a bad file fails before anything is written
        metrics = quantization_metrics(
            before_after(model, qat_model, ticks), record, args.data, args.max_frames
        )
    try:
        result = export_speck(exported, args.out, provenance=provenance(), bias_ticks=ticks)
    except SpeckIncompatible as error:
        print(
            f"spiking-attitude export speck: {record['_path']}: Speck cannot run this network:",
            file=sys.stderr,
        )
        for violation in error.violations:
            print(f"  {violation}", file=sys.stderr)
        return 1
    except QuantizationError as error:
        raise InputError(
            record["_path"], "state_dict", "weights that survive 8-bit quantization", str(error)
        ) from None
    print(
        f"wrote {result.config_path} (cores {result.cores}; bias ticks per frame {result.bias_ticks}; "
        f"samna validated: {result.samna_validated})"
    )
    print(result.memory_table)
    if metrics is not None:
        write_json(Path(args.out) / "quantization_metrics.json", metrics)
        for name in [k for k in metrics if isinstance(metrics[k], dict)]:
            m = metrics[name]
            print(
                f"{name:>14}: attitude RMSE {m['attitude_rmse_deg']:.2f} deg, "
                f"MASD {m['attitude_masd_deg']:.2f}; rate RMSE {m['rate_rmse_dps']:.1f} deg/s, "
                f"MASD {m['rate_masd_dps']:.2f}"
            )
    return 0


def run(args: argparse.Namespace) -> int:
    from spiking_attitude.cli.outputs import output_file, output_folder
    from spiking_attitude.errors import InputError
    from spiking_attitude.train.checkpoint import build_model, read_checkpoint

    (output_folder if args.target == "speck" else output_file)(args.out)
    if args.verify_steps < 0:
        raise InputError(None, "--verify-steps", "0 or a positive number of steps", str(args.verify_steps))
    if args.target != "speck" and (args.data or args.qat_config):
        raise InputError(None, "--data/--qat-config", "only with 'export speck'", args.target)
    if args.host_part and args.target != "onnx":
        raise InputError(None, "--host-part", "only with 'export onnx'", args.target)
    record = read_checkpoint(args.checkpoint)
    model = build_model(record)
    if args.host_part:
        if not hasattr(model, "host_part"):
            raise InputError(
                record["_path"], "model", "a chip/host model with a host part (speck_hybrid)", model.spec.name
            )
        model = model.host_part().eval()
    if args.target == "onnx":
        return _onnx(args, model)
    if args.target == "nir":
        return _nir(args, model)
    return _speck(args, model, record)
