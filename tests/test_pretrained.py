"""The shipped pretrained estimators: present, loadable by name, documented, and deployable.

These run on the real files in ``spiking_attitude/pretrained`` (a few MB each), so a checkpoint that
stops loading, loses its model card or no longer maps onto Speck fails here.
"""

from __future__ import annotations

import math

import pytest
import torch

from spiking_attitude import load_checkpoint, models
from spiking_attitude.provenance import REPOSITORY_ROOT
from spiking_attitude.train.checkpoint import PRETRAINED_DIR, available_pretrained, read_checkpoint

pytestmark = pytest.mark.usefixtures("one_torch_thread")

SHIPPED = ("vision", "vision_snn", "vision_gyro", "speck", "speck_hybrid")


def test_the_issue_s_estimators_are_shipped():
    assert set(SHIPPED) <= set(available_pretrained())


@pytest.mark.parametrize("name", SHIPPED)
def test_shipped_estimator_loads_by_name_with_its_card_and_metrics(name):
    path = PRETRAINED_DIR / f"{name}.pt"
    assert path.stat().st_size < 8e6  # a few MB
    record = read_checkpoint(name)
    assert record["model"]["name"] == name
    assert record["optimizer"] is None and record["rng"] is None  # slim: weights and description only
    assert record["provenance"]["git_revision"]
    evaluation = record["metrics"]["evaluation"]
    reference = evaluation["reference"]["attitude_rmse_deg"]
    assert math.isfinite(evaluation["attitude_rmse_deg"]) and math.isfinite(reference)
    card = (PRETRAINED_DIR / f"{name}.md").read_text(encoding="utf-8")
    assert f"`{name}`" in card and record["provenance"]["git_revision"] in card
    assert f"| {name} | {evaluation['attitude_rmse_deg']:.2f} |" in card
    assert f"| mean training label | {reference:.2f} |" in card
    assert str(REPOSITORY_ROOT) not in card  # data paths are shown from the repository root
    status = next((line for line in card.splitlines() if line.startswith("**Status.**")), "")
    if evaluation["attitude_rmse_deg"] > 0.9 * reference:  # the card must say so first
        assert "attitude" in status.lower() or status.startswith("**Status.** Not yet better"), status
        assert "not yet better than the mean-label predictor" in status.lower(), status
    rate, rate_reference = evaluation["rate_rmse_dps"], evaluation["reference"]["rate_rmse_dps"]
    if rate > 0.9 * rate_reference:
        assert "rate" in status.lower() or status.startswith("**Status.** Not yet better"), status

    model = load_checkpoint(name)
    assert models.count_parameters(model) == models.count_parameters(
        models.build(name, **record["model"]["options"])
    )
    frames = torch.rand(3, 1, *model.input_shape).round()
    aux = torch.randn(3, 1, model.aux_size) if model.aux_size else None  # the gyro of vision_gyro
    state = model.initial_state(1)
    stepped = []
    with torch.no_grad():
        for t, frame in enumerate(frames):
            estimate, state = model.step(frame, state, None if aux is None else aux[t])
            stepped.append(estimate)
        whole, _ = model(frames, model.initial_state(1), aux)
    assert torch.allclose(torch.stack(stepped), whole, atol=1e-5)
    assert torch.isfinite(whole).all()


def test_shipped_speck_passes_the_checker_and_quantizes_to_nonzero_8_bit():
    from deployment.speck import check_model
    from deployment.speck.extract import extract
    from deployment.speck.quantize import check_not_all_zero, quantize_graph

    model = load_checkpoint("speck")
    assert check_model(model) == []
    quantized = quantize_graph(extract(model))
    check_not_all_zero(quantized)  # raises naming the layer otherwise
    for layer in quantized.layers:
        assert -128 <= int(layer.weight.min()) and int(layer.weight.max()) <= 127  # 8-bit signed
        assert int(layer.weight.abs().max()) > 0


def test_shipped_speck_is_accepted_by_sinabs_dynapcnn_network():
    """sinabs' real DynapcnnNetwork; only the samna module is stood in for (tests/fake_samna.py): the
    chip and its driver cannot be here."""
    pytest.importorskip("sinabs")
    from fake_samna import fake_samna

    from deployment.speck.sinabs_bridge import to_sinabs

    model = load_checkpoint("speck")
    network, input_shape = to_sinabs(model, quantized=True)
    with fake_samna():
        from sinabs.backend.dynapcnn import DynapcnnNetwork
        from sinabs.backend.dynapcnn.chips.speck2f import Speck2FConfigBuilder

        chip = DynapcnnNetwork(network, input_shape=input_shape, discretize=True)
        cores = Speck2FConfigBuilder.map_layers_to_cores(chip.dynapcnn_layers)
    assert len(chip.dynapcnn_layers) == len(model.chip)  # every chip layer on the chip, none dropped
    assert len(set(cores.values())) == len(model.chip)  # one core each


@pytest.mark.parametrize("name", SHIPPED)
def test_ship_config_is_the_config_the_shipped_estimator_was_trained_with(name):
    """``experiments/configs/train_<name>_ship.yaml`` (bases merged) is the config the shipped
    checkpoint records, except ``optim.max_steps``: the shipped runs were stopped by hand, and the
    ship config ends where they stopped, at or after the shipped (best) step."""
    from spiking_attitude.train import load_config
    from spiking_attitude.train.config import config_defaults
    from spiking_attitude.train.run_dir import config_differences

    record = read_checkpoint(name)
    config = load_config(REPOSITORY_ROOT / "experiments" / "configs" / f"train_{name}_ship.yaml", False)
    plain, recorded = config.to_plain(), record["config"]
    for section in (plain, recorded):  # the data was at the repository root of whoever trained
        section["data"]["splits"] = "/".join(section["data"]["splits"].split("/")[-3:])
        if section["model"].get("init"):  # relative to the run (record) or absolute (loaded config)
            section["model"]["init"] = "/".join(str(section["model"]["init"]).split("/")[-2:])
    differences = config_differences(recorded, plain, config_defaults())  # a later field at its default
    assert all(field == "optim.max_steps" for field, _, _ in differences), differences
    assert record["progress"]["step"] <= config.optim.max_steps


def _strings(value):
    if isinstance(value, dict):
        for key, item in value.items():
            yield str(key)
            yield from _strings(item)
    elif isinstance(value, (list, tuple)):
        for item in value:
            yield from _strings(item)
    elif isinstance(value, str):
        yield value


@pytest.mark.parametrize("name", SHIPPED)
def test_shipped_records_and_cards_name_no_absolute_path_and_a_clean_revision(name):
    """Cards and records read the same on any machine: no absolute path, and the code as a commit
    plus what differed from it (never a bare ``-dirty``)."""
    import re

    record = read_checkpoint(name)
    record.pop("_path", None)
    absolute = [
        s for s in _strings({k: v for k, v in record.items() if k != "state_dict"}) if s.startswith("/")
    ]
    assert not absolute, absolute
    prov = record["provenance"]
    assert re.fullmatch(r"[0-9a-f]{40}", prov["git_revision"])
    assert prov["git_modified"] == "not recorded" or isinstance(prov["git_modified"], list)
    assert not prov["command"].startswith("/")
    assert prov["run_dir"].split("/")[0] in ("runs", "studies")  # a training run or a study's run
    card = (PRETRAINED_DIR / f"{name}.md").read_text(encoding="utf-8")
    assert "-dirty" not in card and not re.search(r"(^|[\s`(])/(work|tmp|home|root|usr)/", card)
    code = next(line for line in card.splitlines() if line.startswith("- Code:"))
    assert ("a clean checkout" in code) == (prov["git_modified"] == [])
    assert "README" not in card  # the reference moved to docs/


def test_a_run_record_is_made_portable_when_shipped(tmp_path):
    """What ship_pretrained does to an older record: absolute paths made relative to the run
    directory, the program's folder dropped, ``-dirty`` split into the commit and a note."""
    import experiments.ship_pretrained as ship

    run = tmp_path / "runs" / "r"
    record = {
        "config": {"data": {"splits": str(tmp_path / "data" / "splits.yaml"), "train": None}, "model": {}},
        "provenance": {
            "git_revision": "a" * 40 + "-dirty",
            "command": f"{tmp_path}/venv/bin/x train --out {run}",
        },
        "metrics": {"evaluation": {"files": [str(tmp_path / "data" / "test" / "t.h5")]}},
    }
    portable = ship.portable_record(record, run, root=tmp_path)
    assert portable["config"]["data"]["splits"] == "../../data/splits.yaml"
    assert portable["metrics"]["evaluation"]["files"] == ["../../data/test/t.h5"]
    assert portable["provenance"]["git_revision"] == "a" * 40
    assert portable["provenance"]["git_modified"] == "not recorded"
    assert portable["provenance"]["command"] == "x train --out runs/r"
    assert portable["provenance"]["run_dir"] == "runs/r"
    assert str(tmp_path) not in repr(portable)
    clean = ship.portable_record({"provenance": {"git_revision": "b" * 40}}, run, root=tmp_path)
    assert clean["provenance"]["git_modified"] == []  # no "-dirty" in an older record meant clean
    assert "a clean checkout" in ship.code_line(clean["provenance"])
    listed = ship.code_line({"git_revision": "c" * 40, "git_modified": ["spiking_attitude/x.py"]})
    assert "local changes to `spiking_attitude/x.py`" in listed


def test_shipped_speck_hybrid_chip_part_maps_and_host_part_exports(tmp_path):
    pytest.importorskip("sinabs")
    pytest.importorskip("onnxruntime")
    from fake_samna import fake_samna

    from deployment.onnx.export import export_onnx
    from deployment.onnx.runtime import OnnxStreamingRunner
    from deployment.speck import check_model
    from deployment.speck.sinabs_bridge import to_sinabs

    model = load_checkpoint("speck_hybrid")
    assert check_model(model) == []
    network, input_shape = to_sinabs(model, quantized=True)
    with fake_samna():
        from sinabs.backend.dynapcnn import DynapcnnNetwork
        from sinabs.backend.dynapcnn.chips.speck2f import Speck2FConfigBuilder

        chip = DynapcnnNetwork(network, input_shape=input_shape, discretize=True)
        cores = Speck2FConfigBuilder.map_layers_to_cores(chip.dynapcnn_layers)
    assert len(set(cores.values())) == 3
    host = model.host_part()
    runner = OnnxStreamingRunner(export_onnx(host, tmp_path / "host.onnx"))
    spikes = torch.poisson(
        torch.full((1, *host.input_shape), 0.3), generator=torch.Generator().manual_seed(0)
    )
    with torch.no_grad():
        estimate, _ = host.step(spikes, host.initial_state(1))
    onnx_estimate, _ = runner.step(spikes, runner.initial_state(1))
    assert float((estimate - torch.from_numpy(onnx_estimate)).abs().max()) <= 1e-4


def test_the_card_of_a_converted_checkpoint_says_how_it_was_made(tmp_path):
    """A ``speck`` made by ANN-to-SNN conversion took no optimiser step as a spiking network: its card
    names the ANN, its steps and the conversion's parameters, and calls the config the ANN's."""
    import experiments.ship_pretrained as ship

    path = REPOSITORY_ROOT / "experiments" / "init" / "speck_converted_long.pt"
    assert ship.main([str(path), "--name", "speck", "--out", str(tmp_path), "--speck-bias-ticks", "16"]) == 0
    card = (tmp_path / "speck.md").read_text(encoding="utf-8")
    shipped = read_checkpoint(tmp_path / "speck.pt")
    assert shipped["provenance"]["run_dir"] == "runs/speck_study/ann_long"
    assert shipped["deployment"] == {"speck": {"bias_ticks": 16}}  # what export speck then uses
    assert "- On Speck: biases added 16 times a 5 ms frame (slow clock 3200 Hz)" in card
    assert "- splits: `data/recipe_cpu_30min/splits.yaml`" in card  # from the ANN's run, not experiments/init
    made = next(line for line in card.splitlines() if line.startswith("- Made by ANN-to-SNN conversion"))
    assert "`speck_ann` trained for 12000 optimiser steps" in made
    assert "99.9th percentile" in made and "16 spikes per step" in made and "membrane floor 0.0" in made
    assert "not fine-tuned" in made
    assert "## Config (the ANN's training)" in card and "- Trained:" not in card
    trained = read_checkpoint("vision")  # an ordinary training run keeps its line
    assert ship.conversion_lines(trained) == []
    assert ship.training_lines(trained["provenance"], trained["progress"])[0].startswith("- Trained:")
