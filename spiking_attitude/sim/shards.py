"""A dataset config cut into N disjoint shards, and the merge of the shards' manifests.

``simulate-dataset --shard K/N`` simulates the K-th of N parts of a dataset config, so that a SLURM
array job (``--shard $SLURM_ARRAY_TASK_ID/$SLURM_ARRAY_TASK_COUNT``) or one Ray/Dask task per shard
makes a large dataset on many machines; ``simulate-dataset --merge`` then joins the shards' manifests
into the ``manifest.json`` and ``splits.yaml`` a whole run would have written.

Layout of a sharded output folder (the shards may run on machines with a shared file system, or
write separate folders that are copied together before the merge: no two shards write the same
path)::

    DIR/<split>/<scene>_<seed>.h5            the sequences, as a whole run writes them
    DIR/shards/manifest-K-of-N.json          one per shard: a manifest of that shard's sequences
    DIR/manifest.json, DIR/splits.yaml       written by the merge only

Design choices:
- The assignment of sequences to shards is a pure function of the config: longest sequence first,
  each to the shard with the least simulated time so far (ties to the lower shard). Every machine
  computes the same assignment with no coordination, and the shards' loads differ by at most one
  sequence's duration, which a round-robin over the config's order does not promise.
- A sequence depends only on its own flight, scene, camera and event model, never on which other
  sequences run beside it, so a shard's files equal the whole run's byte for byte.
- A shard manifest records a digest of the config it was made from and its K and N. The merge
  refuses, before it writes anything, shards of another config, shards of different N (they would
  overlap), missing shards, a sequence in two shards or in none, and a sequence file that is absent.
"""

from __future__ import annotations

import hashlib
import json
import re
from dataclasses import dataclass
from pathlib import Path
from typing import Any

from spiking_attitude.errors import InputError

SHARDS_FOLDER = "shards"
_SHARD_TEXT = re.compile(r"^\s*(\d+)\s*/\s*(\d+)\s*$")
_MANIFEST_NAME = re.compile(r"^manifest-(\d+)-of-(\d+)\.json$")


@dataclass(frozen=True)
class Shard:
    """The ``index``-th (1-based) of ``count`` parts of a dataset config."""

    index: int
    count: int

    @classmethod
    def parse(cls, text: str, option: str = "--shard") -> Shard:
        """``"K/N"`` with ``1 <= K <= N``; anything else is an :class:`InputError` naming ``option``."""
        match = _SHARD_TEXT.match(str(text))
        if match is None:
            raise InputError(None, option, "K/N with integers 1 <= K <= N (e.g. 2/8)", repr(text))
        index, count = int(match.group(1)), int(match.group(2))
        if count < 1 or not 1 <= index <= count:
            raise InputError(None, option, "K/N with integers 1 <= K <= N (e.g. 2/8)", repr(text))
        return cls(index, count)

    @property
    def label(self) -> str:
        return f"{self.index}/{self.count}"

    def manifest_path(self, out_dir: str | Path) -> Path:
        return Path(out_dir) / SHARDS_FOLDER / f"manifest-{self.index}-of-{self.count}.json"


def longest_first(durations: list[float]) -> list[int]:
    """Job indices, longest first (ties in config order): the order that leaves the least idle tail
    when a pool of workers takes them one by one (a long sequence started last would run alone)."""
    return sorted(range(len(durations)), key=lambda i: (-durations[i], i))


def assign_shards(durations: list[float], count: int) -> list[int]:
    """The 0-based shard of each job: longest first, each to the least loaded shard (ties to the
    lower shard). Deterministic: the same durations and count give the same assignment anywhere."""
    load = [0.0] * count
    shard_of = [0] * len(durations)
    for i in longest_first(durations):
        target = min(range(count), key=lambda s: (load[s], s))
        shard_of[i] = target
        load[target] += durations[i]
    return shard_of


def shard_jobs(durations: list[float], shard: Shard, source: str = "--shard") -> list[int]:
    """Indices (in config order) of the jobs of ``shard``; at most one shard per sequence."""
    if shard.count > len(durations):
        raise InputError(
            None,
            source,
            f"N at most the config's {len(durations)} sequences (else a shard has nothing to simulate)",
            shard.label,
        )
    shard_of = assign_shards(durations, shard.count)
    return [i for i, s in enumerate(shard_of) if s == shard.index - 1]


def config_digest(name: str, raw: dict[str, Any]) -> str:
    """SHA-256 of the config's name and canonical content: equal digests, equal datasets."""
    text = json.dumps({"name": name, "config": raw}, sort_keys=True, default=str)
    return hashlib.sha256(text.encode()).hexdigest()


def _read_json(path: Path) -> dict[str, Any]:
    try:
        data = json.loads(path.read_text())
    except json.JSONDecodeError as err:
        raise InputError(path, None, "valid JSON", str(err)) from None
    if not isinstance(data, dict):
        raise InputError(path, None, "a shard manifest (a JSON mapping)")
    return data


def read_shard_manifests(
    out_dir: str | Path, digest: str, config_source: str, files_by_job: list[str]
) -> list[dict[str, Any]]:
    """Every shard manifest under ``out_dir/shards``, checked to be one complete, disjoint set of
    shards of the config with ``digest`` whose sequence files all exist; ordered by shard index.

    ``files_by_job`` holds each job's relative file in config order (the set the shards must cover).
    """
    folder = Path(out_dir) / SHARDS_FOLDER
    paths = sorted(folder.glob("manifest-*.json")) if folder.is_dir() else []
    if not paths:
        raise InputError(
            folder, None, "shard manifests (manifest-K-of-N.json) from simulate-dataset --shard K/N"
        )
    manifests: list[dict[str, Any]] = []
    for path in paths:
        named = _MANIFEST_NAME.match(path.name)
        data = _read_json(path)
        shard = data.get("shard")
        if (
            named is None
            or not isinstance(shard, dict)
            or [shard.get("index"), shard.get("count")] != [int(named.group(1)), int(named.group(2))]
        ):
            raise InputError(
                path, "shard", "the K and N of the file's name manifest-K-of-N.json", repr(shard)
            )
        if data.get("config_digest") != digest:
            raise InputError(
                path,
                "config_digest",
                f"a shard of the dataset config {config_source} (digest {digest[:12]})",
                f"a shard of {data.get('config_file')!r} (digest {str(data.get('config_digest'))[:12]})",
            )
        data["_path"] = path
        manifests.append(data)
    count = manifests[0]["shard"]["count"]
    for data in manifests:
        if data["shard"]["count"] != count:
            raise InputError(
                data["_path"],
                "shard.count",
                f"shards of one split into N = {count} (as {manifests[0]['_path'].name}); "
                "shards of different N overlap",
                str(data["shard"]["count"]),
            )
    present = {data["shard"]["index"] for data in manifests}
    missing = [f"{k}/{count}" for k in range(1, count + 1) if k not in present]
    if missing:
        raise InputError(
            folder, None, f"all {count} shards before the merge", f"missing {', '.join(missing)}"
        )
    manifests.sort(key=lambda d: d["shard"]["index"])
    holder: dict[str, Path] = {}
    expected = set(files_by_job)
    for data in manifests:
        for entries in data.get("splits", {}).values():
            for entry in entries:
                file = entry.get("file")
                if file not in expected:
                    raise InputError(
                        data["_path"], "splits", "only sequences of the dataset config", repr(file)
                    )
                if file in holder:
                    raise InputError(
                        data["_path"],
                        "splits",
                        "each sequence in one shard only (disjoint shards)",
                        f"{file} also in {holder[file].name}",
                    )
                holder[file] = data["_path"]
                if not (Path(out_dir) / file).is_file():
                    raise InputError(
                        Path(out_dir) / file, None, f"the sequence file that {data['_path'].name} lists"
                    )
    absent = [file for file in files_by_job if file not in holder]
    if absent:
        raise InputError(folder, None, "every sequence of the config in one shard", f"none has {absent[0]}")
    return manifests
