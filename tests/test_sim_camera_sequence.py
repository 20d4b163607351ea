"""End to end: ``spiking-attitude simulate`` files read back, are deterministic, stream in chunks and
have plausible event rates in every scene; the dataset generator writes splits and a manifest."""

import itertools
import json

import h5py
import numpy as np
import pytest
import yaml

from spiking_attitude.cli.main import main
from spiking_attitude.data import DataConfig, SequenceFrames, SliceDataset, WindowKey, load_splits
from spiking_attitude.errors import InputError
from spiking_attitude.events import DOWNWARD_MOUNT, open_recording, read_recording
from spiking_attitude.sim.camera import CameraModel
from spiking_attitude.sim.dataset import generate_dataset, parse_config, read_manifest
from spiking_attitude.sim.event_camera import EventCameraSimulator
from spiking_attitude.sim.flight import simulate_flight
from spiking_attitude.sim.scenes import build_scene
from spiking_attitude.sim.simulate import simulate_sequence

STREAMS = ["fc/attitude", "fc/rate", "gt/attitude", "gt/rate", "imu/acc", "imu/gyro", "motors"]


def test_simulate_command_writes_a_readable_recording(tmp_path, capsys):
    out = tmp_path / "arena.h5"
    args = ["--scene", "arena", "--duration", "0.4", "--seed", "3", "--resolution", "quarter"]
    code = main(["simulate", *args, "--out", str(out), "--no-progress"])
    assert code == 0
    assert "wrote" in capsys.readouterr().out
    rec = read_recording(out)
    a = rec.attrs
    assert (a["width"], a["height"], a["sensor_width"], a["sensor_height"], a["subsample"]) == (
        160,
        120,
        640,
        480,
        4,
    )
    assert a["scene"] == "arena" and a["source"] == "sim" and a["seed"] == 3 and a["duration_us"] == 400_000
    assert a["camera_model"] == "equidistant_fisheye"
    np.testing.assert_array_equal(rec.camera_mount, DOWNWARD_MOUNT)
    cam = CameraModel(subsample=4)
    np.testing.assert_allclose(a["camera_intrinsics"], [cam.focal_px, cam.focal_px, *cam.principal_point])
    assert json.loads(a["dvs_params"])["threshold_on"] == 0.2
    assert np.asarray(a["motor_positions"]).shape == (4, 2)
    ev = rec.events
    assert len(ev) > 1000
    assert ev.t.min() >= 0 and ev.t.max() <= 400_000 and np.all(np.diff(ev.t) >= 0)
    assert ev.x.max() < 160 and ev.y.max() < 120
    assert sorted(rec.state) == STREAMS
    assert all(s.rate_hz == pytest.approx(1000.0, rel=1e-6) for s in rec.state.values())
    with open_recording(out) as lazy:  # ms_to_idx points at the first event of each millisecond
        window = lazy.events_between(100_000, 101_000)
        assert np.all((window.t >= 100_000) & (window.t < 101_000))
        assert len(window) == np.sum((ev.t >= 100_000) & (ev.t < 101_000))


def test_command_line_errors_are_one_line(tmp_path, capsys):
    with pytest.raises(SystemExit) as exc:
        main(
            ["simulate", "--scene", "moon", "--duration", "1", "--seed", "0", "--out", str(tmp_path / "x.h5")]
        )
    assert exc.value.code == 2
    assert main(["simulate-dataset", "--config", str(tmp_path / "missing.yaml"), "--out", str(tmp_path)]) == 2
    err = capsys.readouterr().err
    assert "missing.yaml" in err and "Traceback" not in err


def test_same_seed_gives_identical_files(tmp_path):
    paths = [
        simulate_sequence("office", 0.3, 5, "quarter", tmp_path / f"{name}.h5", progress=False)
        for name in ("a", "b")
    ]
    other = simulate_sequence("office", 0.3, 6, "quarter", tmp_path / "c.h5", progress=False)
    with h5py.File(paths[0]) as fa, h5py.File(paths[1]) as fb, h5py.File(other) as fc:
        for name in ("events/x", "events/y", "events/t", "events/p", "events/ms_to_idx", "state/gt/attitude"):
            np.testing.assert_array_equal(fa[name][()], fb[name][()])
        assert not np.array_equal(fa["events/t"][()], fc["events/t"][()])
        assert not np.array_equal(fa["state/gt/attitude"][()], fc["state/gt/attitude"][()])


def test_events_stream_in_bounded_chunks():
    scene = build_scene("arena")
    flight = simulate_flight(0.3, 2, scene.envelope)
    sim = EventCameraSimulator(scene, CameraModel(subsample=4), seed=2)
    chunks = list(sim.run(flight.pose_at, 300_000, chunk_events=500))
    assert len(chunks) > 3
    step_max = max(len(c) for c in chunks)
    assert step_max < 500 + 19_200  # a chunk is released as soon as it holds chunk_events
    assert all(later.t[0] >= earlier.t[-1] for earlier, later in itertools.pairwise(chunks))


@pytest.mark.parametrize("scene", ["arena", "office", "outdoor", "poster"])
def test_event_rates_are_plausible_in_every_scene(scene, tmp_path):
    """Half resolution, one second of a real flight: tens of thousands to millions of events per
    second, ON and OFF roughly balanced."""
    rep = simulate_sequence(scene, 1.0, 11, "half", tmp_path / "s.h5", progress=False, report=True)
    rate = rep.n_events / 1.0
    assert 2e4 < rate < 2e7
    with open_recording(rep.path) as rec:
        on, off = rec.polarity_counts()
    assert 0.3 < on / (on + off) < 0.7


def test_simulated_file_feeds_the_data_pipeline(tmp_path):
    """A half-resolution file through ``spiking_attitude.data``: every event lands in its frame and
    channel, labels and aux are the stored streams at the frame end times, and a training window reads."""
    path = simulate_sequence("poster", 0.2, 4, "half", tmp_path / "p.h5", progress=False)
    rec = read_recording(path)
    config = DataConfig(window_us=5000, resolution="half", labels="gt", aux="gyro", slice_frames=20)
    seq = SequenceFrames(path, config)
    assert seq.frame_shape == (2, 240, 320) and seq.n_frames == 40
    frames = seq.frames(0, seq.n_frames)
    ev = rec.events
    inside = ev.t < seq.n_frames * config.window_us
    k = ev.t[inside] // config.window_us
    for channel, polarity in ((0, 1), (1, 0)):  # ON first
        sel = ev.p[inside] == polarity
        expected = np.zeros((seq.n_frames, 240, 320))
        np.add.at(expected, (k[sel], ev.y[inside][sel], ev.x[inside][sel]), 1)
        np.testing.assert_array_equal(frames[:, channel], expected)
    # 1 kHz streams: frame k ends on sample 5 (k + 1).
    idx = 5 * (np.arange(seq.n_frames) + 1)
    att, rate = rec.state["gt/attitude"].values[idx], rec.state["gt/rate"].values[idx]
    expected_labels = np.column_stack([att[:, 0], att[:, 1], rate[:, 0], rate[:, 1]])
    np.testing.assert_allclose(seq.labels(0, seq.n_frames), expected_labels, atol=1e-6)
    np.testing.assert_array_equal(seq.aux(0, seq.n_frames), rec.state["imu/gyro"].values[idx])
    item = SliceDataset([seq], config, transforms=[])[WindowKey(0, 20, 1, 0)]
    np.testing.assert_array_equal(item["frames"], frames[30:40])
    assert item["frames"].sum() > 100 and np.abs(expected_labels).max() > 0.01


def tiny_config(**extra):
    return {
        "name": "tiny",
        "resolution": "quarter",
        "splits": {
            "train": [{"scene": "arena", "duration_s": 0.2, "seeds": [1, 2]}],
            "test": [{"scene": "poster", "duration_s": 0.2, "seeds": [1]}],
        },
        **extra,
    }


def test_dataset_generation_writes_splits_and_manifest(tmp_path):
    config = parse_config(tiny_config(), "tiny.yaml")
    manifest_path = generate_dataset(config, tmp_path / "ds", workers=2, progress=False)
    manifest = read_manifest(manifest_path)
    assert manifest["format"] == 1 and manifest["resolution"] == "quarter"
    entries = manifest["splits"]["train"]
    assert [(e["scene"], e["seed"], e["duration_s"]) for e in entries] == [
        ("arena", 1, 0.2),
        ("arena", 2, 0.2),
    ]
    assert all(e["n_events"] > 0 for e in entries)
    rec = read_recording(entries[0]["path"])
    assert rec.attrs["seed"] == 1 and rec.attrs["subsample"] == 4
    # The split file is the data pipeline's format.
    splits = load_splits(tmp_path / "ds" / "splits.yaml")
    assert sorted(splits) == ["test", "train"] and len(splits["train"]) == 2
    assert yaml.safe_load((tmp_path / "ds" / "splits.yaml").read_text())["test"] == ["test/poster_1.h5"]
    # A second run keeps the finished files.
    again = read_manifest(generate_dataset(config, tmp_path / "ds", workers=1, progress=False))
    assert all(e.get("reused") for split in again["splits"].values() for e in split)


def test_dataset_generation_simulates_a_changed_flight_again(tmp_path):
    """A file is reused only for the same flight: moving a flight (its envelope) re-simulates it."""
    splits = {"test": [{"scene": "poster", "duration_s": 0.2, "seeds": [1]}]}
    first = parse_config({"name": "tiny", "resolution": "quarter", "splits": splits}, "tiny.yaml")
    generate_dataset(first, tmp_path / "ds", workers=1, progress=False)
    moved = {"test": [{**splits["test"][0], "envelope": {"centre": [0.1, 0.0]}}]}
    second = parse_config({"name": "tiny", "resolution": "quarter", "splits": moved}, "tiny.yaml")
    manifest = read_manifest(generate_dataset(second, tmp_path / "ds", workers=1, progress=False))
    (entry_,) = manifest["splits"]["test"]
    assert not entry_.get("reused")
    stored = json.loads(read_recording(entry_["path"]).attrs["flight_envelope"])
    assert stored["centre"] == [0.1, 0.0]
    again = read_manifest(generate_dataset(second, tmp_path / "ds", workers=1, progress=False))
    assert again["splits"]["test"][0].get("reused")


@pytest.mark.parametrize("change", [{"dvs": {"refractory_us": 50.0}}, {"stepping": {"max_change": 0.25}}])
def test_dataset_generation_simulates_a_changed_event_model_again(tmp_path, change):
    """A file is reused only for the same event model: other DVS or stepping parameters re-simulate."""
    splits = {"test": [{"scene": "poster", "duration_s": 0.1, "seeds": [1]}]}
    first = parse_config({"name": "tiny", "resolution": "quarter", "splits": splits}, "tiny.yaml")
    generate_dataset(first, tmp_path / "ds", workers=1, progress=False)
    second = parse_config({"name": "tiny", "resolution": "quarter", "splits": splits, **change}, "tiny.yaml")
    (entry_,) = read_manifest(generate_dataset(second, tmp_path / "ds", workers=1, progress=False))["splits"][
        "test"
    ]
    assert not entry_.get("reused")
    ((section, values),) = change.items()
    stored = json.loads(read_recording(entry_["path"]).attrs[f"{section}_params"])
    assert all(stored[k] == v for k, v in values.items())
    again = read_manifest(generate_dataset(second, tmp_path / "ds", workers=1, progress=False))
    assert again["splits"]["test"][0].get("reused")


def test_an_entry_may_fly_another_scene_seed(tmp_path):
    """An entry's ``scene_seed`` flies its flights in another build of the scene (its own file name,
    recorded in the file and the manifest); the dataset's own seed keeps the plain names; the same
    flight seed in two scene seeds is two flights, and the same one twice is refused."""
    splits = {
        "train": [
            {"scene": "poster", "duration_s": 0.1, "seeds": [1]},
            {"scene": "poster", "duration_s": 0.1, "seeds": [1], "scene_seed": 5},
            {"scene": "poster", "duration_s": 0.1, "seeds": [2], "scene_seed": 0},
        ]
    }
    config = parse_config({"name": "tiny", "resolution": "quarter", "splits": splits}, "tiny.yaml")
    assert [job.relative_path for job in config.jobs] == [
        "train/poster_1.h5",
        "train/poster-s5_1.h5",
        "train/poster_2.h5",
    ]
    manifest = read_manifest(generate_dataset(config, tmp_path / "ds", workers=1, progress=False))
    entries = manifest["splits"]["train"]
    assert [e["scene_seed"] for e in entries] == [0, 5, 0]
    plain, other = (read_recording(e["path"]) for e in entries[:2])
    assert plain.attrs["scene_seed"] == 0 and other.attrs["scene_seed"] == 5
    assert plain.attrs["seed"] == other.attrs["seed"] == 1
    # Another poster under the same flight: other events (the labels are the same flight's).
    assert entries[0]["n_events"] != entries[1]["n_events"]
    again = read_manifest(generate_dataset(config, tmp_path / "ds", workers=1, progress=False))
    assert all(e.get("reused") for e in again["splits"]["train"])
    twice = {"train": [splits["train"][1], {**splits["train"][1], "duration_s": 0.2}]}
    with pytest.raises(InputError) as exc:
        parse_config({"name": "tiny", "splits": twice}, "twice.yaml")
    assert exc.value.field == "splits.train[1].seeds[0]" and "scene seed 5" in exc.value.found


def entry(**kw):
    return {"splits": {"train": [{"scene": "arena", "duration_s": 1, "seeds": [1], **kw}]}}


@pytest.mark.parametrize(
    "change, field",
    [
        ({"resolution": "huge"}, "resolution"),
        ({"colour": 1}, "colour"),
        (entry(scene="mars"), "splits.train[0].scene"),
        (entry(duration_s=-1), "splits.train[0].duration_s"),
        (entry(envelope={"height": 2}), "splits.train[0].envelope.height"),
        (entry(scene_seed=-1), "splits.train[0].scene_seed"),
        ({"dvs": {"threshold": 0.3}}, "dvs.threshold"),
        (
            {
                "splits": {
                    "a": [{"scene": "arena", "duration_s": 1, "seeds": [1]}],
                    "b": [{"scene": "arena", "duration_s": 2, "seeds": [1]}],
                }
            },
            "splits.b[0].seeds[0]",
        ),
    ],
)
def test_dataset_config_errors_name_the_field(change, field):
    with pytest.raises(InputError) as exc:
        parse_config({**tiny_config(), **change}, "bad.yaml")
    assert exc.value.source == "bad.yaml"
    assert exc.value.field == field


def test_a_dataset_worker_reports_simulated_time_as_it_goes(tmp_path):
    """simulate-dataset's bar moves with the simulated time inside a worker, not only when a whole
    sequence ends: the worker's job puts (index, microseconds) increments on the shared queue while
    it simulates, and they add up to the sequence's length."""
    import queue

    from spiking_attitude.sim.dataset import _run_job

    config = parse_config(
        {
            "name": "progress",
            "resolution": "quarter",
            "splits": {"train": [{"scene": "arena", "duration_s": 0.3, "seeds": [5]}]},
        },
        "inline",
    )
    increments = queue.SimpleQueue()
    _run_job(config.jobs[0], config, str(tmp_path), increments, index=7)
    items = []
    while not increments.empty():
        items.append(increments.get())
    assert len(items) >= 2  # several increments, not one at the end
    assert {index for index, _ in items} == {7}
    assert sum(us for _, us in items) == pytest.approx(0.3e6, rel=0.05)
