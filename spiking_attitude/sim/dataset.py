"""A whole simulated dataset from one YAML config: sequences per split, in parallel processes.

Config (``experiments/configs/dataset_*.yaml``)::

    name: demo
    resolution: half            # full | half | quarter (every sequence)
    scene_seed: 0               # which arena/office/...: the same place for every sequence
    camera_seed: 0              # which sensor (threshold mismatch): the same camera for every sequence
    blur_px: 1.0                # optional optical blur in sensor pixels
    dvs: {refractory_us: 100}   # optional DvsParams overrides
    stepping: {max_change: 0.5} # optional SteppingParams overrides
    flight: {...}               # optional FlightConfig overrides (nested, as FlightConfig.from_dict)
    splits:
      train:
        - {scene: arena, duration_s: 20, seeds: [1, 2, 3, 4]}
        - {scene: arena, duration_s: 20, seeds: [31, 32], scene_seed: 3}   # another arena
      test:
        - {scene: arena, duration_s: 15, seeds: [201], envelope: {centre: [2.0, 0.0]}}

``envelope`` overrides fields of the scene's :class:`~spiking_attitude.sim.pilot.FlightEnvelope` (for
instance, test flights over an unseen part of the arena). An entry's ``scene_seed`` overrides the
dataset's for its flights: the same kind of scene built from another seed (another hall with other
floor mats, markings and wall equipment), so a training set can span several places while the test
flights stay in one that no training flight saw. A flight (scene, scene seed, seed, envelope) may
appear only once in the whole config: the same flight in two splits would leak.

Output folder::

    DIR/splits.yaml      split -> list of files (the format of spiking_attitude.data.splits: a training
                         config's ``data.splits`` can point at it directly)
    DIR/manifest.json    format, name, config, resolution, provenance, and per split the entries
                         {file, scene, seed, duration_s, n_events, wall_s, envelope}
    DIR/<split>/<scene>_<seed>.h5   (<scene>-s<scene seed>_<seed>.h5 for an entry's own scene seed)
    DIR/shards/manifest-K-of-N.json   instead of the two files above, for the K-th of N shards
                         (``--shard K/N``; :mod:`spiking_attitude.sim.shards`), until the merge

Design choices:
- Config is data, validated up front: every problem is an InputError naming the file and the field.
- Work is a list of independent jobs run by a process pool (``spawn`` start method, so no worker
  inherits a parent's numba threads); each worker limits its numba threads to its share of the cores.
  Jobs start longest first, so the run ends with short sequences rather than one long sequence on
  one core while the others idle. A sequence is not cut into time chunks: the camera's state at a
  cut (every pixel's reference level and refractory time, the noise generator's position, the
  adaptive step that led there) exists only after simulating everything before it, and a chunk that
  started afresh would give different events, so the output would no longer be bit-identical.
- Finished files are kept: a sequence whose file exists with the same scene, seed, duration,
  resolution, simulator version, flight envelope, flight config and blur is not simulated again
  (rerunning a killed generation resumes it); a file that differs in any of them, for instance a test
  flight moved to another part of the arena, is simulated again rather than silently reused.
  The manifest is written last, atomically.
- ``device`` (``simulate-dataset --device``) is where every sequence renders: ``cpu`` (numba, the
  default), ``torch:cpu``, ``cuda`` or ``cuda:N`` (:mod:`spiking_attitude.sim.render_torch`). It is
  checked before any work starts. A file is reused only if its ``camera_backend`` attribute matches
  the run's (``numba``, ``torch-float64``, ``torch-float32``; files without one are numba's): the
  backends' events agree only within a tolerance, so a dataset never mixes them silently.
"""

from __future__ import annotations

import dataclasses
import json
import os
import queue as queue_module
import time
from concurrent.futures import FIRST_COMPLETED, ProcessPoolExecutor, wait
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import yaml

from spiking_attitude.errors import InputError
from spiking_attitude.sim.camera import RESOLUTIONS
from spiking_attitude.sim.dvs import DvsParams
from spiking_attitude.sim.event_camera import SteppingParams
from spiking_attitude.sim.scenes import available
from spiking_attitude.sim.shards import Shard, config_digest, longest_first, read_shard_manifests, shard_jobs

MANIFEST_FORMAT = 1
_TOP_KEYS = {
    "name",
    "resolution",
    "scene_seed",
    "camera_seed",
    "blur_px",
    "dvs",
    "stepping",
    "flight",
    "splits",
    "description",
}
_ENTRY_KEYS = {"scene", "duration_s", "seeds", "envelope", "scene_seed"}


@dataclass(frozen=True)
class SequenceJob:
    """One sequence to simulate."""

    split: str
    scene: str
    seed: int
    duration_s: float
    envelope: dict[str, Any] = field(default_factory=dict)
    scene_seed: int | None = None  # None: the dataset's scene seed

    @property
    def relative_path(self) -> str:
        scene = self.scene if self.scene_seed is None else f"{self.scene}-s{self.scene_seed}"
        return f"{self.split}/{scene}_{self.seed}.h5"

    def scene_seed_in(self, config: DatasetConfig) -> int:
        """The scene seed this sequence is flown in: its own, else the dataset's."""
        return config.scene_seed if self.scene_seed is None else self.scene_seed


@dataclass(frozen=True)
class DatasetConfig:
    """A validated dataset config."""

    name: str
    resolution: str
    scene_seed: int
    camera_seed: int
    blur_px: float
    dvs: DvsParams
    stepping: SteppingParams
    flight: dict[str, Any]
    jobs: tuple[SequenceJob, ...]
    source: str = ""
    raw: dict[str, Any] = field(default_factory=dict)

    @property
    def splits(self) -> list[str]:
        return list(dict.fromkeys(job.split for job in self.jobs))

    @property
    def total_seconds(self) -> float:
        return float(sum(job.duration_s for job in self.jobs))


def _int(value: Any, src: str, where: str, minimum: int = 0) -> int:
    if isinstance(value, bool) or not isinstance(value, int) or value < minimum:
        raise InputError(src, where, f"an integer >= {minimum}", repr(value))
    return value


def _params(cls, value: Any, src: str, where: str):
    if value is None:
        return cls()
    if not isinstance(value, dict):
        raise InputError(src, where, "a mapping of parameters", repr(value))
    names = {f.name for f in dataclasses.fields(cls)}
    for key in value:
        if key not in names:
            raise InputError(src, f"{where}.{key}", f"one of {sorted(names)}")
    try:
        return cls(**value)
    except (TypeError, ValueError) as err:
        raise InputError(src, where, "valid parameters", str(err)) from None


def parse_config(data: Any, source: str = "dataset config") -> DatasetConfig:
    """Validate plain data (the YAML mapping) into a :class:`DatasetConfig`."""
    from spiking_attitude.sim.flight import FlightConfig
    from spiking_attitude.sim.pilot import FlightEnvelope

    src = source
    if not isinstance(data, dict):
        raise InputError(src, None, "a mapping with at least 'splits'")
    for key in data:
        if key not in _TOP_KEYS:
            raise InputError(src, str(key), f"one of {sorted(_TOP_KEYS)}")
    name = str(data.get("name", Path(source).stem))
    resolution = data.get("resolution", "half")
    if resolution not in RESOLUTIONS:
        raise InputError(src, "resolution", f"one of {sorted(RESOLUTIONS)}", repr(resolution))
    scene_seed = _int(data.get("scene_seed", 0), src, "scene_seed")
    camera_seed = _int(data.get("camera_seed", 0), src, "camera_seed")
    blur = data.get("blur_px", 1.0)
    if isinstance(blur, bool) or not isinstance(blur, (int, float)) or not 0.1 <= blur <= 10:
        raise InputError(src, "blur_px", "a blur between 0.1 and 10 sensor pixels", repr(blur))
    dvs = _params(DvsParams, data.get("dvs"), src, "dvs")
    stepping = _params(SteppingParams, data.get("stepping"), src, "stepping")
    flight = data.get("flight") or {}
    FlightConfig.from_dict(flight, f"{src}: flight")  # validates; raises InputError naming the field
    splits = data.get("splits")
    if not isinstance(splits, dict) or not splits:
        raise InputError(src, "splits", "a mapping of split names to lists of {scene, duration_s, seeds}")
    envelope_fields = {f.name for f in dataclasses.fields(FlightEnvelope)}
    jobs: list[SequenceJob] = []
    seen: dict[tuple, str] = {}
    files: dict[str, str] = {}
    for split, entries in splits.items():
        where_split = f"splits.{split}"
        if not isinstance(split, str) or not split.isidentifier():
            raise InputError(src, where_split, "a split name made of letters, digits and underscores")
        if not isinstance(entries, list) or not entries:
            raise InputError(
                src, where_split, "a non-empty list of {scene, duration_s, seeds}", repr(entries)
            )
        for i, entry in enumerate(entries):
            where = f"{where_split}[{i}]"
            if not isinstance(entry, dict):
                raise InputError(src, where, "a mapping {scene, duration_s, seeds}", repr(entry))
            for key in entry:
                if key not in _ENTRY_KEYS:
                    raise InputError(src, f"{where}.{key}", f"one of {sorted(_ENTRY_KEYS)}")
            scene = entry.get("scene")
            if scene not in available():
                raise InputError(src, f"{where}.scene", f"one of {available()}", repr(scene))
            duration = entry.get("duration_s")
            if isinstance(duration, bool) or not isinstance(duration, (int, float)) or not duration > 0:
                raise InputError(src, f"{where}.duration_s", "a positive duration in seconds", repr(duration))
            seeds = entry.get("seeds")
            if not isinstance(seeds, list) or not seeds:
                raise InputError(
                    src, f"{where}.seeds", "a non-empty list of non-negative integers", repr(seeds)
                )
            envelope = entry.get("envelope") or {}
            if not isinstance(envelope, dict):
                raise InputError(
                    src, f"{where}.envelope", "a mapping of FlightEnvelope fields", repr(envelope)
                )
            for key in envelope:
                if key not in envelope_fields:
                    raise InputError(src, f"{where}.envelope.{key}", f"one of {sorted(envelope_fields)}")
            envelope = {k: tuple(v) if isinstance(v, list) else v for k, v in envelope.items()}
            own_scene_seed = None
            if "scene_seed" in entry:
                own_scene_seed = _int(entry["scene_seed"], src, f"{where}.scene_seed")
                if own_scene_seed == scene_seed:  # the dataset's own: the same files as without
                    own_scene_seed = None
            for j, seed in enumerate(seeds):
                seed = _int(seed, src, f"{where}.seeds[{j}]")
                flown_in = scene_seed if own_scene_seed is None else own_scene_seed
                key = (scene, flown_in, seed, json.dumps(envelope, sort_keys=True, default=str))
                if key in seen:
                    raise InputError(
                        src,
                        f"{where}.seeds[{j}]",
                        "each flight (scene, scene seed, seed, envelope) only once in the dataset",
                        f"{scene} (scene seed {flown_in}) seed {seed} also in {seen[key]}",
                    )
                seen[key] = where_split
                job = SequenceJob(split, scene, seed, float(duration), envelope, own_scene_seed)
                if job.relative_path in files:
                    raise InputError(
                        src,
                        f"{where}.seeds[{j}]",
                        "each file <split>/<scene>_<seed>.h5 only once (one envelope per flight)",
                        f"{job.relative_path} also from {files[job.relative_path]}",
                    )
                files[job.relative_path] = where
                jobs.append(job)
    for job in jobs:  # the envelopes must be valid for their scene
        _envelope_for(job, scene_seed, src)
    return DatasetConfig(
        name,
        resolution,
        scene_seed,
        camera_seed,
        float(blur),
        dvs,
        stepping,
        dict(flight),
        tuple(jobs),
        src,
        data,
    )


def load_config(path: str | os.PathLike[str]) -> DatasetConfig:
    path = Path(path)
    if not path.is_file():
        raise InputError(path, None, "an existing YAML dataset config")
    try:
        data = yaml.safe_load(path.read_text())
    except yaml.YAMLError as err:
        raise InputError(path, None, "valid YAML", str(err).splitlines()[0]) from None
    return parse_config(data, str(path))


def _envelope_for(job: SequenceJob, scene_seed: int, source: str):
    from spiking_attitude.sim.scenes import scene_envelope

    base = scene_envelope(job.scene)
    if not job.envelope:
        return base
    try:
        return dataclasses.replace(base, **job.envelope)
    except InputError as err:
        where = f"envelope of {job.scene} seed {job.seed}: {err.field}"
        raise InputError(source, where, err.expected, err.found) from None
    except TypeError as err:
        raise InputError(
            source, f"envelope of {job.scene} seed {job.seed}", "valid fields", str(err)
        ) from None


# ------------------------------------------------------------------------------------------ running


def _worker_init(threads: int) -> None:
    import numba

    numba.set_num_threads(max(1, min(threads, numba.config.NUMBA_NUM_THREADS)))


class _DirectProgress:
    """The queue interface of ``_run_job``'s progress for a job run in this process: each
    ``(index, microseconds)`` goes straight to the bar instead of through a queue."""

    def __init__(self, advance) -> None:
        self._advance = advance

    def put(self, item: tuple[int, int]) -> None:
        index, us = item
        self._advance(index, us / 1e6)


def _run_job(
    job: SequenceJob,
    config: DatasetConfig,
    out_dir: str,
    progress_queue: Any = None,
    index: int = 0,
    device: str = "cpu",
) -> dict[str, Any]:
    """Simulate one sequence; with ``progress_queue`` (a queue shared with the parent process) put
    ``(index, microseconds)`` on it as the simulated time advances."""
    from spiking_attitude.sim.flight import FlightConfig
    from spiking_attitude.sim.simulate import simulate_sequence

    on_progress = None if progress_queue is None else (lambda us: progress_queue.put((index, int(us))))
    t = time.perf_counter()
    rep = simulate_sequence(
        job.scene,
        job.duration_s,
        job.seed,
        config.resolution,
        Path(out_dir) / job.relative_path,
        scene_seed=job.scene_seed_in(config),
        camera_seed=config.camera_seed,
        flight_config=FlightConfig.from_dict(config.flight, config.source),
        dvs=config.dvs,
        stepping=config.stepping,
        blur_px=config.blur_px,
        envelope=_envelope_for(job, config.scene_seed, config.source) if job.envelope else None,
        progress=False,
        report=True,
        on_progress=on_progress,
        device=device,
    )
    return {"n_events": rep.n_events, "wall_s": round(time.perf_counter() - t, 2)}


def _existing(
    path: Path, job: SequenceJob, config: DatasetConfig, flight, backend: str = "numba"
) -> dict[str, Any] | None:
    """The manifest entry of an already simulated, matching file (else None); ``flight`` is the
    dataset's parsed :class:`~spiking_attitude.sim.flight.FlightConfig`, ``backend`` the run's
    camera backend (:func:`~spiking_attitude.sim.render_torch.backend_label`)."""
    from spiking_attitude.events import RecordingFile
    from spiking_attitude.sim.simulate import SIMULATOR_VERSION, event_model_identity, flight_identity

    if not path.is_file():
        return None
    identity = flight_identity(_envelope_for(job, config.scene_seed, config.source), flight, config.blur_px)
    identity.update(event_model_identity(config.dvs, config.stepping))
    try:
        with RecordingFile(path) as rec:
            a = rec.attrs
            same = (
                a.get("scene") == job.scene
                and int(a.get("seed", -1)) == job.seed
                and int(a.get("duration_us", -1)) == round(job.duration_s * 1e6)
                and int(a.get("subsample", 0)) == RESOLUTIONS[config.resolution]
                and str(a.get("simulator_version")) == SIMULATOR_VERSION
                and str(a.get("camera_backend", "numba")) == backend
                and int(a.get("scene_seed", -1)) == job.scene_seed_in(config)
                and int(a.get("camera_seed", -1)) == config.camera_seed
                and all(a.get(key) == value for key, value in identity.items())
            )
            return {"n_events": rec.n_events, "wall_s": None} if same else None
    except (InputError, OSError):
        return None


def generate_dataset(
    config: DatasetConfig,
    out_dir: str | os.PathLike[str],
    workers: int = 1,
    force: bool = False,
    progress: bool = True,
    shard: Shard | None = None,
    device: str = "cpu",
) -> Path:
    """Simulate every sequence of ``config`` into ``out_dir``; returns the manifest's path.

    With ``shard`` (the K-th of N parts, :mod:`spiking_attitude.sim.shards`) only that shard's
    sequences are simulated and the manifest is the shard's, ``out_dir/shards/manifest-K-of-N.json``;
    :func:`merge_shards` writes ``manifest.json`` and ``splits.yaml`` once every shard is done.
    Sequences start longest first, so that no long sequence runs alone at the end while the other
    workers idle. ``device``: where the camera renders (module docstring); a bad one fails here,
    before any work.
    """
    from spiking_attitude.sim.flight import FlightConfig
    from spiking_attitude.sim.render_torch import backend_label, parse_device

    device = parse_device(device)
    backend = backend_label(device)

    durations = [job.duration_s for job in config.jobs]
    selected = list(range(len(config.jobs))) if shard is None else shard_jobs(durations, shard)
    out = Path(out_dir)
    out.mkdir(parents=True, exist_ok=True)
    flight = FlightConfig.from_dict(config.flight, config.source)
    results: dict[int, dict[str, Any]] = {}
    todo: list[int] = []
    chosen = set(selected)
    for index in (i for i in longest_first(durations) if i in chosen):
        job = config.jobs[index]
        done = None if force else _existing(out / job.relative_path, job, config, flight, backend)
        if done is not None:
            results[index] = {**done, "reused": True}
        else:
            todo.append(index)
    bar = None
    if progress:
        from tqdm import tqdm

        bar = tqdm(
            total=sum(config.jobs[i].duration_s for i in todo), desc=f"dataset {config.name}", unit="sim s"
        )
    t0 = time.perf_counter()
    shown: dict[int, float] = {}  # simulated seconds of each sequence already on the bar

    def advance(index: int, seconds: float) -> None:
        if bar is None:
            return
        step = max(0.0, min(seconds, config.jobs[index].duration_s - shown.get(index, 0.0)))
        shown[index] = shown.get(index, 0.0) + step
        bar.update(step)

    if workers <= 1 or len(todo) <= 1:
        direct = _DirectProgress(advance) if bar is not None else None  # the bar moves during the job
        for index in todo:
            results[index] = _run_job(config.jobs[index], config, str(out), direct, index, device)
            advance(index, config.jobs[index].duration_s)
    else:
        import multiprocessing

        threads = max(1, (os.cpu_count() or 1) // workers)
        context = multiprocessing.get_context("spawn")
        manager = context.Manager() if bar is not None else None
        shared = manager.Queue() if manager is not None else None

        def drain() -> None:
            while shared is not None:
                try:
                    item, us = shared.get_nowait()
                except queue_module.Empty:
                    return
                advance(item, us / 1e6)

        try:
            with ProcessPoolExecutor(
                workers, mp_context=context, initializer=_worker_init, initargs=(threads,)
            ) as pool:
                futures = {
                    pool.submit(_run_job, config.jobs[i], config, str(out), shared, i, device): i
                    for i in todo
                }
                pending = set(futures)
                while pending:
                    done, pending = wait(pending, timeout=0.5, return_when=FIRST_COMPLETED)
                    drain()
                    for future in done:
                        index = futures[future]
                        results[index] = future.result()
                        advance(index, config.jobs[index].duration_s)
        finally:
            if manager is not None:
                manager.shutdown()
    if bar is not None:
        bar.n = bar.total  # the float increments' rounding, not a lost second
        bar.refresh()
        bar.close()
    wall_s = round(time.perf_counter() - t0, 2)
    manifest = _manifest(config, selected, results, wall_s, workers)
    if shard is not None:
        manifest["shard"] = {"index": shard.index, "count": shard.count}
        manifest["config_digest"] = config_digest(config.name, config.raw)
        path = shard.manifest_path(out)
        path.parent.mkdir(exist_ok=True)
        _write_atomic(path, json.dumps(manifest, indent=2, default=str))
        return path
    return _write_outputs(out, manifest)


def _manifest(
    config: DatasetConfig,
    selected: list[int],
    results: dict[int, dict[str, Any]],
    wall_s: float,
    workers: int,
) -> dict[str, Any]:
    """The manifest of the jobs ``selected`` (indices into ``config.jobs``), in config order."""
    from spiking_attitude.provenance import provenance

    chosen = set(selected)
    return {
        "format": MANIFEST_FORMAT,
        "name": config.name,
        "config_file": config.source,
        "config": config.raw,
        "resolution": config.resolution,
        "scene_seed": config.scene_seed,
        "camera_seed": config.camera_seed,
        "total_duration_s": float(sum(config.jobs[i].duration_s for i in selected)),
        "wall_s": wall_s,
        "workers": workers,
        "splits_file": "splits.yaml",
        "splits": {
            split: [
                {
                    "file": job.relative_path,
                    "scene": job.scene,
                    "seed": job.seed,
                    "scene_seed": job.scene_seed_in(config),
                    "duration_s": job.duration_s,
                    "envelope": job.envelope,
                    **results[index],
                }
                for index, job in enumerate(config.jobs)
                if job.split == split and index in chosen
            ]
            for split in config.splits
        },
        "provenance": provenance(),
    }


def _write_outputs(out: Path, manifest: dict[str, Any]) -> Path:
    """``splits.yaml`` (split -> files, the data pipeline's format), then ``manifest.json``."""
    splits = {split: [e["file"] for e in entries] for split, entries in manifest["splits"].items()}
    _write_atomic(out / "splits.yaml", yaml.safe_dump(splits, sort_keys=False))
    manifest_path = out / "manifest.json"
    _write_atomic(manifest_path, json.dumps(manifest, indent=2, default=str))
    return manifest_path


def merge_shards(config: DatasetConfig, out_dir: str | os.PathLike[str]) -> Path:
    """Join the shard manifests under ``out_dir/shards`` into the ``manifest.json`` and
    ``splits.yaml`` of the whole dataset; returns the manifest's path.

    Every check (same config, one N, all shards, disjoint, files present) passes before anything
    is written. The merged manifest lists the sequences in config order with the figures their
    shard recorded, ``wall_s`` and ``workers`` summed over the shards, and each shard's own
    figures and provenance under ``shards``.
    """
    out = Path(out_dir)
    files = [job.relative_path for job in config.jobs]
    shards = read_shard_manifests(out, config_digest(config.name, config.raw), config.source, files)
    by_file = {
        entry["file"]: entry for data in shards for entries in data["splits"].values() for entry in entries
    }
    results = {
        index: {k: v for k, v in by_file[file].items() if k not in _JOB_FIELDS}
        for index, file in enumerate(files)
    }
    wall_s = round(sum(float(data.get("wall_s") or 0.0) for data in shards), 2)
    workers = sum(int(data.get("workers") or 0) for data in shards)
    manifest = _manifest(config, list(range(len(files))), results, wall_s, workers)
    manifest["shards"] = [
        {
            "index": data["shard"]["index"],
            "count": data["shard"]["count"],
            "manifest": data["_path"].relative_to(out).as_posix(),
            "wall_s": data.get("wall_s"),
            "workers": data.get("workers"),
            "provenance": data.get("provenance"),
        }
        for data in shards
    ]
    return _write_outputs(out, manifest)


#: The manifest entry fields that come from the job itself (the rest are the simulation's figures).
_JOB_FIELDS = {"file", "scene", "seed", "duration_s", "envelope"}


def _write_atomic(path: Path, text: str) -> None:
    tmp = path.with_name(f".{path.name}.tmp{os.getpid()}")
    tmp.write_text(text)
    os.replace(tmp, path)


def read_manifest(path: str | os.PathLike[str]) -> dict[str, Any]:
    """A dataset manifest, with ``file`` entries resolved against its folder."""
    path = Path(path)
    if path.is_dir():
        path = path / "manifest.json"
    if not path.is_file():
        raise InputError(path, None, "an existing dataset manifest (manifest.json)")
    try:
        manifest = json.loads(path.read_text())
    except json.JSONDecodeError as err:
        raise InputError(path, None, "valid JSON", str(err)) from None
    if manifest.get("format") != MANIFEST_FORMAT:
        raise InputError(path, "format", f"manifest format {MANIFEST_FORMAT}", repr(manifest.get("format")))
    for entries in manifest.get("splits", {}).values():
        for e in entries:
            e["path"] = str((path.parent / e["file"]).resolve())
    return manifest
