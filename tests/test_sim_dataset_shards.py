"""``simulate-dataset --shard K/N`` and ``--merge``: two shards give the same files, byte for byte,
and the same ``splits.yaml`` as one whole run; bad K/N, missing, overlapping or foreign shards are one
clear error each, before anything is written."""

import json
import shutil

import pytest
import yaml

from spiking_attitude.cli.main import main
from spiking_attitude.errors import InputError
from spiking_attitude.sim.dataset import generate_dataset, merge_shards, parse_config, read_manifest
from spiking_attitude.sim.shards import Shard, assign_shards, longest_first, shard_jobs

# Three short quarter-resolution sequences of unequal length in two splits (seconds of test time).
TINY = {
    "name": "tiny_shards",
    "resolution": "quarter",
    "splits": {
        "train": [{"scene": "arena", "duration_s": 0.2, "seeds": [1, 2]}],
        "test": [{"scene": "poster", "duration_s": 0.1, "seeds": [1]}],
    },
}


def h5_files(folder):
    return sorted(p.relative_to(folder).as_posix() for p in folder.rglob("*.h5"))


# --- the assignment -------------------------------------------------------------------------------


def test_longest_first_order_shortens_the_idle_tail():
    """A pool that takes jobs in config order runs the long one last, alone; longest first does not."""
    durations = [1.0, 1.0, 1.0, 3.0]
    assert longest_first(durations) == [3, 0, 1, 2]

    def makespan(order, workers=2):
        free = [0.0] * workers
        for i in order:
            k = free.index(min(free))
            free[k] += durations[i]
        return max(free)

    assert makespan(range(4)) == 4.0
    assert makespan(longest_first(durations)) == 3.0


@pytest.mark.parametrize("count", [1, 2, 3, 5, 7])
def test_shards_are_disjoint_complete_balanced_and_deterministic(count):
    durations = [20.0, 15.0, 15.0, 10.0, 5.0, 5.0, 30.0, 12.5]
    shards = [shard_jobs(durations, Shard(k, count)) for k in range(1, count + 1)]
    flat = sorted(i for jobs in shards for i in jobs)
    assert flat == list(range(len(durations)))  # every job in exactly one shard
    loads = [sum(durations[i] for i in jobs) for jobs in shards]
    assert max(loads) - min(loads) <= max(durations)
    assert assign_shards(durations, count) == assign_shards(list(durations), count)
    assert all(jobs == sorted(jobs) for jobs in shards)  # config order within a shard


def test_two_shards_balance_by_duration_not_by_position():
    assert assign_shards([30.0, 10.0, 10.0, 10.0], 2) == [0, 1, 1, 1]


@pytest.mark.parametrize("text", ["0/2", "3/2", "2", "a/b", "1/0", "-1/2", "1/2/3", ""])
def test_bad_shard_text_names_the_option(text):
    with pytest.raises(InputError) as exc:
        Shard.parse(text)
    assert exc.value.field == "--shard" and "1 <= K <= N" in exc.value.expected


def test_more_shards_than_sequences_is_an_error():
    with pytest.raises(InputError) as exc:
        shard_jobs([1.0, 2.0], Shard(1, 3))
    assert "at most the config's 2 sequences" in exc.value.expected


def test_bad_shard_on_the_command_line_is_one_line_before_work(tmp_path, capsys):
    config = tmp_path / "tiny.yaml"
    config.write_text(yaml.safe_dump(TINY))
    for text in ("3/2", "4/4"):
        out = tmp_path / f"out_{text.replace('/', '_')}"
        assert main(["simulate-dataset", "--config", str(config), "--out", str(out), "--shard", text]) == 2
        err = capsys.readouterr().err.strip()
        assert len(err.splitlines()) == 1 and "--shard" in err
        assert not out.exists() or not h5_files(out)  # nothing simulated


def test_a_file_name_may_come_from_one_flight_only():
    """Two envelopes for the same scene and seed in one split would write one file twice."""
    splits = {
        "train": [
            {"scene": "arena", "duration_s": 0.1, "seeds": [1]},
            {"scene": "arena", "duration_s": 0.1, "seeds": [1], "envelope": {"centre": [0.5, 0.0]}},
        ]
    }
    with pytest.raises(InputError) as exc:
        parse_config({"name": "dup", "splits": splits}, "dup.yaml")
    assert exc.value.field == "splits.train[1].seeds[0]" and "train/arena_1.h5" in exc.value.found


# --- two shards against one whole run -------------------------------------------------------------


@pytest.fixture(scope="module")
def runs(tmp_path_factory):
    """One whole run, and the same config in two shards through the command line (shard 1, a merge
    that must fail for the missing shard 2, shard 2, the merge)."""
    root = tmp_path_factory.mktemp("shards")
    config_path = root / "tiny.yaml"
    config_path.write_text(yaml.safe_dump(TINY, sort_keys=False))
    config = parse_config(TINY, str(config_path))
    whole = root / "whole"
    generate_dataset(config, whole, workers=1, progress=False)
    sharded = root / "sharded"
    base = ["simulate-dataset", "--config", str(config_path), "--out", str(sharded), "--no-progress"]
    assert main([*base, "--shard", "1/2", "--workers", "1"]) == 0
    early_merge = main([*base, "--merge"])
    early_outputs = [(sharded / name).exists() for name in ("manifest.json", "splits.yaml")]
    assert main([*base, "--shard", "2/2", "--workers", "1"]) == 0
    assert main([*base, "--merge"]) == 0
    return {"config": config, "whole": whole, "sharded": sharded, "early": (early_merge, early_outputs)}


def test_two_shards_give_the_whole_runs_files_byte_for_byte(runs):
    whole, sharded = runs["whole"], runs["sharded"]
    files = h5_files(whole)
    assert files == ["test/poster_1.h5", "train/arena_1.h5", "train/arena_2.h5"]
    assert h5_files(sharded) == files
    for name in files:
        assert (sharded / name).read_bytes() == (whole / name).read_bytes(), name
    assert (sharded / "splits.yaml").read_bytes() == (whole / "splits.yaml").read_bytes()


def test_the_shards_split_the_config_and_the_merge_joins_their_manifests(runs):
    sharded = runs["sharded"]
    one = json.loads((sharded / "shards" / "manifest-1-of-2.json").read_text())
    two = json.loads((sharded / "shards" / "manifest-2-of-2.json").read_text())
    files_of = [{e["file"] for entries in m["splits"].values() for e in entries} for m in (one, two)]
    assert files_of == [{"train/arena_1.h5", "test/poster_1.h5"}, {"train/arena_2.h5"}]
    whole, merged = read_manifest(runs["whole"]), read_manifest(sharded)
    fields = ("file", "scene", "seed", "duration_s", "n_events")
    assert {s: [[e[f] for f in fields] for e in entries] for s, entries in merged["splits"].items()} == {
        s: [[e[f] for f in fields] for e in entries] for s, entries in whole["splits"].items()
    }
    assert merged["total_duration_s"] == whole["total_duration_s"]
    assert [(s["index"], s["count"]) for s in merged["shards"]] == [(1, 2), (2, 2)]


def test_a_merge_with_a_shard_missing_fails_and_writes_nothing(runs):
    code, outputs = runs["early"]
    assert code == 2 and outputs == [False, False]


def _copy(runs, tmp_path):
    folder = tmp_path / "copy"
    shutil.copytree(runs["sharded"], folder)
    for name in ("manifest.json", "splits.yaml"):
        (folder / name).unlink()
    return folder


def _merge_error(config, folder) -> InputError:
    with pytest.raises(InputError) as exc:
        merge_shards(config, folder)
    assert not (folder / "manifest.json").exists() and not (folder / "splits.yaml").exists()
    return exc.value


def test_a_merge_refuses_a_shard_of_another_config(runs, tmp_path):
    """Shard 2/2 of a config that differs (here only in its name) is another dataset's shard."""
    folder = _copy(runs, tmp_path)
    other = parse_config({**TINY, "name": "another"}, "another.yaml")
    generate_dataset(other, folder, workers=1, progress=False, shard=Shard(2, 2))  # reuses the file
    err = _merge_error(runs["config"], folder)
    assert err.field == "config_digest" and err.source.endswith("manifest-2-of-2.json")
    assert "another.yaml" in err.found


def test_a_merge_refuses_shards_of_different_counts(runs, tmp_path):
    """Shard 1/3 beside 1/2 and 2/2 overlaps them."""
    folder = _copy(runs, tmp_path)
    generate_dataset(runs["config"], folder, workers=1, progress=False, shard=Shard(1, 3))
    err = _merge_error(runs["config"], folder)
    assert err.field == "shard.count" and "overlap" in err.expected


def test_a_merge_refuses_a_sequence_in_two_shards(runs, tmp_path):
    folder = _copy(runs, tmp_path)
    path = folder / "shards" / "manifest-2-of-2.json"
    two = json.loads(path.read_text())
    one = json.loads((folder / "shards" / "manifest-1-of-2.json").read_text())
    two["splits"]["test"] = one["splits"]["test"]
    path.write_text(json.dumps(two))
    err = _merge_error(runs["config"], folder)
    assert "one shard only" in err.expected and "test/poster_1.h5" in err.found


def test_a_merge_refuses_a_missing_sequence_file(runs, tmp_path):
    folder = _copy(runs, tmp_path)
    (folder / "train" / "arena_2.h5").unlink()
    err = _merge_error(runs["config"], folder)
    assert err.source.endswith("arena_2.h5") and "manifest-2-of-2.json" in err.expected


def test_a_merge_without_shards_names_the_folder(tmp_path, capsys):
    config = tmp_path / "tiny.yaml"
    config.write_text(yaml.safe_dump(TINY))
    code = main(["simulate-dataset", "--config", str(config), "--out", str(tmp_path / "none"), "--merge"])
    assert code == 2
    err = capsys.readouterr().err.strip()
    assert "shards" in err and "--shard K/N" in err and len(err.splitlines()) == 1


def test_shard_and_merge_together_are_refused(tmp_path, capsys):
    with pytest.raises(SystemExit) as exc:
        main(["simulate-dataset", "--config", "c.yaml", "--out", str(tmp_path), "--shard", "1/2", "--merge"])
    assert exc.value.code == 2
    assert "not allowed with argument" in capsys.readouterr().err
