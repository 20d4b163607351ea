"""Teach ``speck_hybrid``'s chip encoder to produce the spikes vision_snn's encoder produces.

    python experiments/speck_hybrid_distill.py --config experiments/configs/train_speck_hybrid.yaml \
        --steps 600 --out runs/speck_hybrid_distill/distilled.pt

The student is the config's ``model.init`` (a ``speck_hybrid`` warm-started by
``speck_hybrid_init.py``, whose memory, decoder and predictor are vision_snn's); the teacher is the
vision_snn that init names (``--teacher``, default the shipped one). Every step runs a training
window (the config's data section: slices, windows, flips, batch) through both: the loss is the mean
squared difference between the chip's output spike counts (64x16x16) and the teacher's third
encoder layer's binary spikes on the same cells, and only the three chip layers learn (Adam,
``--lr``, gradient norm clipped at 1). The result is a checkpoint of the student, ready for
``evaluate`` or as ``model.init`` of an end-to-end fine-tuning.

Design choices:
- **Why distil.** Trained end to end from the warm start, the hybrid stayed at the mean label
  (validation ratio 1.03 / 1.005 after 600 steps, docs/speck.md): the host part is vision_snn's,
  trained on vision_snn's encoder features, and the new chip layers get only the gradient that
  survives the memory's surrogate and the task's small, noisy error. The teacher's spikes give every
  output cell a target every step, and the host part then reads the features it was trained on.
- **The cells.** The teacher's map is 15x20 over the whole 120x160 frame; the student's 16x16 over
  the central 128 columns with 4 zero rows above and below, i.e. columns 2..17 of the teacher's and
  rows shifted by half a cell: student row r is the mean of teacher rows r-1 and r (zero outside).
- The membranes are carried across the windows of a slice (as the trainer does) and reset with it.
"""

from __future__ import annotations

import argparse
import math
import sys
import time
from pathlib import Path

import torch
import torch.nn.functional as F

from spiking_attitude.errors import InputError
from spiking_attitude.provenance import provenance
from spiking_attitude.train import load_config
from spiking_attitude.train.checkpoint import build_model, origin, read_checkpoint, save_checkpoint
from spiking_attitude.train.data_setup import build_training_data
from spiking_attitude.train.distributed import DistInfo


def teacher_target(spikes: torch.Tensor, out_hw: tuple[int, int]) -> torch.Tensor:
    """Teacher spikes (B, C, 15, 20) on the student's cells (B, C, 16, 16) (module docstring)."""
    h, w = out_hw
    left = (spikes.shape[-1] - w) // 2
    cols = spikes[..., left : left + w]
    padded = F.pad(cols, (0, 0, 1, 1))  # a zero row above and below: (17, 16)
    return 0.5 * (padded[..., :-1, :] + padded[..., 1:, :])[..., :h, :]


def distil(student, teacher, data, steps: int, lr: float, log_every: int = 20, on_log=None):
    chip_parameters = list(student.chip.parameters())
    for parameter in student.parameters():
        parameter.requires_grad_(False)
    for parameter in chip_parameters:
        parameter.requires_grad_(True)
    teacher.eval()
    optimizer = torch.optim.Adam(chip_parameters, lr=lr)
    out_hw = student.chip_output_shape[1:]
    step, epoch, membranes, log = 0, 0, None, []
    started, cpu_started, window_loss = time.perf_counter(), time.process_time(), 0.0
    student.train()
    while step < steps:
        for batch in data.batches(epoch, 0):
            frames = batch["frames"].float()  # (T, B, 2, H, W)
            if batch["reset"] or membranes is None:
                membranes = list(student.initial_state(frames.shape[1])[:3])
            else:
                membranes = [m.detach() for m in membranes]
            loss = frames.new_zeros(())
            for t in range(frames.shape[0]):
                counts, membranes = student.chip_step(student.input_map(frames[t]), membranes)
                with torch.no_grad():
                    x = teacher.normalisation(frames[t], torch.float32)
                    target = teacher_target(teacher.encoder(x), out_hw)
                loss = loss + F.mse_loss(counts, target)
            loss = loss / frames.shape[0]
            optimizer.zero_grad(set_to_none=True)
            loss.backward()
            torch.nn.utils.clip_grad_norm_(chip_parameters, 1.0)
            optimizer.step()
            step += 1
            window_loss += float(loss.detach())
            if step % log_every == 0 or step == steps:
                row = {
                    "step": step,
                    "loss": window_loss / (log_every if step % log_every == 0 else step % log_every),
                    "wall_s": time.perf_counter() - started,
                    "cpu_s": time.process_time() - cpu_started,
                }
                log.append(row)
                print(
                    f"distil: step {step}/{steps}, loss {row['loss']:.4f}, {row['cpu_s']:.0f} CPU-s",
                    flush=True,
                )
                window_loss = 0.0
                if on_log is not None:
                    on_log(log)
            if step >= steps:
                break
        else:
            epoch += 1
            membranes = None
    for parameter in student.parameters():
        parameter.requires_grad_(True)
    return log


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument(
        "--config", type=Path, required=True, help="a speck_hybrid training config (model.init)"
    )
    parser.add_argument("--teacher", default="vision_snn", help="vision_snn checkpoint or pretrained name")
    parser.add_argument("--steps", type=int, default=600)
    parser.add_argument("--lr", type=float, default=1e-3)
    parser.add_argument("--seed", type=int, default=0)
    parser.add_argument("--out", type=Path, required=True, help="checkpoint to write")
    args = parser.parse_args(argv)
    try:
        if args.steps < 1:
            raise InputError(None, "--steps", "a positive number of steps", str(args.steps))
        config = load_config(args.config)
        if config.model.name != "speck_hybrid" or config.model.init is None:
            raise InputError(args.config, "model", "speck_hybrid with a model.init", config.model.name)
        start = read_checkpoint(config.model.init)
        teacher_record = read_checkpoint(args.teacher)
        if teacher_record["model"]["name"] != "vision_snn":
            raise InputError(
                args.teacher, "model.name", "a vision_snn checkpoint", teacher_record["model"]["name"]
            )
        torch.manual_seed(args.seed)
        student, teacher = build_model(start), build_model(teacher_record)
        data = build_training_data(config, DistInfo(), expected_frame_shape=tuple(student.input_shape))
    except InputError as error:
        print(f"error: {error}", file=sys.stderr)
        return 2
    torch.set_num_threads(config.run.threads or 1)
    prov = dict(provenance())
    prov["init"] = origin(start, name=config.model.init)
    prov["teacher"] = origin(teacher_record, name=args.teacher)

    def save(log: list[dict]) -> None:  # after every logged window: an interrupted run keeps its work
        prov["distillation"] = {
            "steps": log[-1]["step"],
            "lr": args.lr,
            "config": str(args.config),
            "log": log,
        }
        save_checkpoint(
            args.out,
            student,
            progress={"step": 0},
            provenance=prov,
            data=start.get("data"),
            config=config.to_plain(),
        )

    log = distil(student, teacher, data, args.steps, args.lr, on_log=save)
    save(log)
    print(f"wrote {args.out} ({log[-1]['cpu_s']:.0f} CPU-s, final loss {log[-1]['loss']:.4f})")
    return 0 if math.isfinite(log[-1]["loss"]) else 1


if __name__ == "__main__":
    sys.exit(main())
