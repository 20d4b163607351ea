"""Training configs: each bad field is one clear error naming the file and the field; shipped configs load."""

import subprocess
import sys
from pathlib import Path

import pytest
import torch
import yaml

from spiking_attitude import models
from spiking_attitude.errors import InputError
from spiking_attitude.train.config import load_config

CONFIGS = Path(__file__).resolve().parents[1] / "experiments" / "configs"


def base_config(files: list[str]) -> dict:
    return {
        "model": {"name": "vision", "options": {"resolution": "quarter"}},
        "data": {"train": files[:1], "val": files[1:2]},
        "optim": {"batch_size": 2, "max_steps": 3},
    }


@pytest.fixture
def two_files(make_recording):
    return [str(make_recording(f"s{i}.h5", duration_s=0.5, width=160, height=120, seed=i)) for i in range(2)]


def write(tmp_path: Path, data) -> Path:
    path = tmp_path / "config.yaml"
    path.write_text(yaml.safe_dump(data) if not isinstance(data, str) else data)
    return path


def test_a_valid_config_has_the_paper_defaults(tmp_path, two_files):
    config = load_config(write(tmp_path, base_config(two_files)))
    assert config.optim.lr == 1e-4
    assert config.optim.attitude_weight == 10.0 and config.optim.rate_weight == 1.0
    assert config.data["slice_frames"] == 100 and config.data["window_frames"] == 10
    assert config.data["flip_polarity"] == 0.5 and config.data["flip_left_right"] == 0.5
    # resolution, crop and aux follow the model; paths are absolute
    assert (
        config.data["resolution"] == "quarter" and config.data["crop"] is None and config.data["aux"] is None
    )
    assert Path(config.data["train"][0]).is_absolute()


def test_relative_paths_are_relative_to_the_config_file(tmp_path, two_files, monkeypatch):
    data = base_config([Path(f).name for f in two_files])
    path = write(tmp_path, data)
    monkeypatch.chdir("/")
    config = load_config(path)
    assert config.data["train"] == [str(Path(two_files[0]).resolve())]


def test_yaml_float_without_dot_is_accepted(tmp_path, two_files):
    text = yaml.safe_dump(base_config(two_files)) + "run: {seed: 3}\n"
    text = text.replace("optim:\n", "optim:\n  lr: 1e-3\n")
    config = load_config(write(tmp_path, text))
    assert config.optim.lr == 1e-3


@pytest.mark.parametrize(
    ("change", "field", "expected"),
    [
        (lambda c: c["optim"].update(learning_rate=1e-3), "optim.learning_rate", "one of the fields lr"),
        (lambda c: c["optim"].update(lr="fast"), "optim.lr", "a number"),
        (lambda c: c["optim"].update(lr=-1.0), "optim.lr", "a positive number"),
        (lambda c: c["optim"].update(batch_size=2.5), "optim.batch_size", "an integer"),
        (lambda c: c["optim"].update(batch_size=True), "optim.batch_size", "an integer"),
        (lambda c: c["optim"].update(max_steps=None), "optim.epochs", "optim.epochs or optim.max_steps"),
        (lambda c: c["run"].update(amp="yes"), "run.amp", "true or false"),
        (lambda c: c["run"].update(amp_dtype="int8"), "run.amp_dtype", "one of 'bfloat16', 'float16'"),
        (lambda c: c["run"].update(device="tpu"), "run.device", "auto, cpu, cuda or cuda:N"),
        (lambda c: c.update(extra={}), "extra", "one of the fields model, data"),
        (lambda c: c["model"].update(name="resnet"), "model.name", "vision_ff"),
        (lambda c: c["model"]["options"].update(depth=3), "model.options.depth", "an option of 'vision'"),
        (lambda c: c.pop("model"), "model", "a required field"),
        (lambda c: c["data"].update(flip_polarity=2.0), "data.flip_polarity", "a probability in [0, 1]"),
        (lambda c: c["data"].update(flip_polarity=True), "data.flip_polarity", "a number"),
        (lambda c: c["data"].update(resolution="half"), "data.resolution", "'quarter', as the model"),
        (lambda c: c["data"].update(slice_frames=95), "data.slice_frames", "a multiple of window_frames"),
        (lambda c: c["data"].update(labels="imu"), "data.labels", "fc or gt"),
        (lambda c: c["data"].update(colour=1), "data.colour", "one of the fields"),
        (lambda c: c["data"].pop("train"), "data.train", "a list of training files, or data.splits"),
        (lambda c: c["data"].update(train="a.h5"), "data.train", "a list of files"),
        (
            lambda c: c["data"].update(val=[{"path": "x.h5", "range": [0.5, 0.2]}]),
            "data.val[0].range",
            "[start",
        ),
    ],
)
def test_bad_fields_are_one_clear_line(tmp_path, two_files, change, field, expected):
    data = base_config(two_files)
    data.setdefault("run", {})
    change(data)
    path = write(tmp_path, data)
    with pytest.raises(InputError) as err:
        load_config(path)
    text = str(err.value)
    assert text.startswith(f"{path}: field '{field}'"), text
    assert expected in text and "\n" not in text


def test_missing_data_file_is_named_with_its_field(tmp_path, two_files):
    data = base_config(two_files)
    data["data"]["val"] = [two_files[1], str(tmp_path / "nowhere.h5")]
    path = write(tmp_path, data)
    with pytest.raises(InputError, match=r"field 'data\.val\[1\]\.path': expected an existing recording"):
        load_config(path)
    load_config(path, check_data_files=False)  # the schema itself is fine


def test_leaking_splits_are_refused(tmp_path, two_files):
    data = base_config(two_files)
    data["data"]["val"] = [{"path": two_files[0], "range": [0.5, 1.0]}]
    with pytest.raises(InputError, match="frames not also in split"):
        load_config(write(tmp_path, data))


def test_not_yaml_and_no_file(tmp_path):
    with pytest.raises(InputError, match=r"expected valid YAML"):
        load_config(write(tmp_path, "model: [unclosed\n"))
    with pytest.raises(InputError, match=r"no_config\.yaml: expected an existing YAML config file"):
        load_config(tmp_path / "no_config.yaml")
    with pytest.raises(InputError, match="expected a YAML mapping"):
        load_config(write(tmp_path, "- a\n- b\n"))


def test_extends_merges_mappings_replaces_the_rest_and_keeps_the_bases_paths(tmp_path, two_files):
    """A config in another folder extends a base: mappings merge key by key, a list replaces the
    base's, and the base's relative paths stay relative to the base's own folder."""
    base_dir, child_dir = tmp_path / "base", tmp_path / "elsewhere" / "child"
    base_dir.mkdir()
    child_dir.mkdir(parents=True)
    for f in two_files:  # the recordings live beside the base config
        Path(f).rename(base_dir / Path(f).name)
    names = [Path(f).name for f in two_files]
    base = base_config(names)
    base["optim"].update(lr=5e-4, weight_decay=0.01)
    base["model"]["options"]["crop"] = [32, 24]
    (base_dir / "base.yaml").write_text(yaml.safe_dump(base))
    child = {
        "extends": "../../base/base.yaml",
        "model": {"options": {"crop": None}},
        "optim": {"lr": 2e-4},
        "data": {"val": [{"path": f"../../base/{names[1]}", "range": [0.0, 0.5]}]},  # from child.yaml
    }
    (child_dir / "child.yaml").write_text(yaml.safe_dump(child))
    config = load_config(child_dir / "child.yaml")
    assert config.model.options == {"resolution": "quarter", "crop": None}
    assert config.optim.lr == 2e-4 and config.optim.weight_decay == 0.01 and config.optim.max_steps == 3
    assert config.data["train"] == [str(base_dir / names[0])]  # the base's path, from the base's folder
    assert config.data["val"] == [{"path": str(base_dir / names[1]), "range": [0.0, 0.5]}]  # replaced
    assert "extends" not in config.to_plain()
    # a chain of two: the grandchild changes one field and inherits everything else
    (child_dir / "grandchild.yaml").write_text("extends: child.yaml\noptim: {max_steps: 7}\n")
    again = load_config(child_dir / "grandchild.yaml")
    assert again.optim.max_steps == 7 and again.optim.lr == 2e-4 and again.data == config.data


@pytest.mark.parametrize(
    "files, expected",
    [
        (
            {"child.yaml": "extends: base.yaml\nrun: {seed: 1}\n"},
            r"base\.yaml: field 'optim\.lr': expected a number",
        ),
        (
            {"child.yaml": "extends: base.yaml\noptim: {lr: 1.0e-4, batch_size: two}\n"},
            r"child\.yaml: field 'optim\.batch_size': expected an integer",
        ),
        (
            {"child.yaml": "extends: missing.yaml\n"},
            r"child\.yaml: field 'extends': expected an existing config",
        ),
        (
            {"child.yaml": "extends: a.yaml\n", "a.yaml": "extends: child.yaml\n"},
            r"field 'extends': expected a chain of configs without a cycle",
        ),
        (
            {"child.yaml": "extends: [base.yaml]\n"},
            r"child\.yaml: field 'extends': expected the path of the config",
        ),
    ],
    ids=["bad field in the base", "bad field in the child", "no base", "cycle", "not a path"],
)
def test_extends_errors_name_the_file_that_holds_the_field(tmp_path, two_files, files, expected):
    base = base_config(two_files)
    base["optim"]["lr"] = "fast"  # wrong in the base, overridden where a child sets optim.lr
    (tmp_path / "base.yaml").write_text(yaml.safe_dump(base))
    for name, text in files.items():
        (tmp_path / name).write_text(text)
    with pytest.raises(InputError, match=expected):
        load_config(tmp_path / "child.yaml")


@pytest.mark.parametrize("path", sorted(CONFIGS.glob("train_*.yaml")), ids=lambda p: p.name)
def test_shipped_configs_are_valid(path):
    config = load_config(path, check_data_files=False)
    assert config.optim.attitude_weight == 10.0
    assert config.data["window_frames"] == 10


def test_every_variant_has_a_paper_config():
    names = {p.name for p in CONFIGS.glob("train_vision*_paper.yaml")}  # (train_speck_paper: deployment)
    variants = ["vision", "vision_motor", "vision_gyro", "vision_ff", "vision_snn"]
    assert names == {f"train_{v}_paper.yaml" for v in variants}
    for v in variants:
        config = load_config(CONFIGS / f"train_{v}_paper.yaml", check_data_files=False)
        assert config.model.name == v and config.optim.lr == 1e-4
        assert config.data["slice_frames"] == 100 and config.data["resolution"] == "half"


def test_cli_reports_one_line_and_status_2(tmp_path, two_files):
    data = base_config(two_files)
    data["optim"]["lr"] = "fast"
    path = write(tmp_path, data)
    proc = subprocess.run(
        [
            sys.executable,
            "-m",
            "spiking_attitude.cli.main",
            "train",
            "--config",
            str(path),
            "--out",
            str(tmp_path / "r"),
        ],
        capture_output=True,
        text=True,
    )
    assert proc.returncode == 2
    assert proc.stderr.strip().splitlines() == [
        f"spiking-attitude train: error: {path}: field 'optim.lr': expected a number, found 'fast' (str)"
    ]
    assert not (tmp_path / "r").exists()  # nothing was started


def _cuda_device(c):
    if torch.cuda.is_available():
        pytest.skip("CUDA is present: run.device cuda is valid here")
    c["run"]["device"] = "cuda"


@pytest.mark.parametrize(
    ("change", "field", "expected"),
    [
        (
            lambda c: c["model"].update(name="visoin"),
            "model.name",
            f"expected one of {', '.join(models.available())}, found 'visoin'",
        ),
        (
            lambda c: c["optim"].update(batch_size="two"),
            "optim.batch_size",
            "expected an integer, found 'two'",
        ),
        (
            lambda c: c["data"].update(train=["nowhere.h5"]),
            "data.train[0].path",
            "expected an existing recording",
        ),
        (_cuda_device, "run.device", "expected cpu or auto on a machine without CUDA"),
    ],
    ids=["unknown model", "wrong type", "missing data file", "cuda without CUDA"],
)
def test_cli_bad_input_is_one_line_status_2_and_nothing_started(
    tmp_path, two_files, capsys, change, field, expected
):
    """Through the command line's entry point: status 2, one line naming file and field, no run dir."""
    from spiking_attitude.cli.main import main

    data = base_config(two_files)
    data["run"] = {"progress": False}
    change(data)
    path = write(tmp_path, data)
    assert main(["train", "--config", str(path), "--out", str(tmp_path / "run")]) == 2
    captured = capsys.readouterr()
    lines = captured.err.strip().splitlines()
    assert len(lines) == 1 and captured.out == "", lines
    assert lines[0].startswith(f"spiking-attitude train: error: {path}: field '{field}': {expected}"), lines
    assert not (tmp_path / "run").exists()


def test_cli_resume_refuses_a_checkpoint_of_another_variant(tmp_path, two_files, capsys):
    """--resume checks the run's last.pt against the config's model, also when config.yaml is gone."""
    from spiking_attitude.cli.main import main

    data = base_config(two_files)
    data["optim"].update(max_steps=1, batch_size=1)
    data["run"] = {"progress": False, "threads": 1}
    data["validation"] = {"enabled": False}
    run = tmp_path / "run"
    assert main(["train", "--config", str(write(tmp_path, data)), "--out", str(run)]) == 0
    capsys.readouterr()
    data["model"]["name"] = "vision_ff"
    other = write(tmp_path, data)
    assert main(["train", "--config", str(other), "--out", str(run), "--resume"]) == 2
    lines = capsys.readouterr().err.strip().splitlines()
    assert len(lines) == 1 and f"{other}: field 'model.name': expected the value the run" in lines[0], lines
    before = (run / "last.pt").read_bytes()
    (run / "config.yaml").unlink()
    assert main(["train", "--config", str(other), "--out", str(run), "--resume"]) == 2
    lines = capsys.readouterr().err.strip().splitlines()
    assert len(lines) == 1, lines
    assert lines[0].startswith(
        f"spiking-attitude train: error: {run / 'last.pt'}: field 'model': expected a "
    )
    assert "'vision_ff'" in lines[0] and "found {'name': 'vision'" in lines[0]
    assert (run / "last.pt").read_bytes() == before


def test_docs_config_table_matches_the_schema():
    """The docs' table of config fields (docs/estimators.md) lists every schema field with its default."""
    import dataclasses
    import re

    from spiking_attitude.data import DataConfig
    from spiking_attitude.train.config import ModelSection, OptimSection, RunSection, ValidationSection
    from spiking_attitude.train.data_setup import FILE_KEYS

    page = (CONFIGS.parents[1] / "docs" / "estimators.md").read_text(encoding="utf-8")
    section = page.split("\n## Training\n")[1].split("\n## ")[0]
    documented = {}
    for line in section.splitlines():
        cells = [c.strip() for c in line.strip().strip("|").split("|")]
        names = re.findall(r"`((?:model|data|optim|validation|run)\.\w+)`", cells[0]) if cells else []
        if names and len(cells) == 4 and re.fullmatch(r"(`[^`]+`(, )?)+", cells[0]):
            documented.update({name: cells[2] for name in names})
    sections = {
        "model": ModelSection,
        "data": DataConfig,
        "optim": OptimSection,
        "validation": ValidationSection,
        "run": RunSection,
    }
    expected = {f"data.{key}": "`null`" for key in FILE_KEYS}
    for prefix, cls in sections.items():
        for f in dataclasses.fields(cls):
            if f.default is not dataclasses.MISSING:
                expected[f"{prefix}.{f.name}"] = f.default
            elif f.default_factory is not dataclasses.MISSING:
                expected[f"{prefix}.{f.name}"] = f.default_factory()
            else:
                expected[f"{prefix}.{f.name}"] = "required"
    assert set(documented) == set(expected)
    model_defaults = {"data.resolution", "data.crop", "data.aux"}  # follow the model, not DataConfig
    for name, text in documented.items():
        if name in model_defaults:
            assert text == "the model's", name
        elif expected[name] == "required":
            assert text == "required", name
        elif name.removeprefix("data.") in FILE_KEYS:
            assert text == "`null`", name
        else:
            assert text.startswith("`") and yaml.safe_load(text.strip("`")) == expected[name], (name, text)
