"""Run a collection: shards of episodes rolled out by worker processes (or in-process for one worker),
each worker with its own env; then the shards are written, in episode order, as one dataset."""

from __future__ import annotations

import json
import multiprocessing as mp
import os
import queue
import shutil
import time
from collections.abc import Callable
from dataclasses import dataclass, field
from pathlib import Path

from lanro import locking
from lanro.atomic import replace_file
from lanro.collect.config import CollectConfig
from lanro.collect.episodes import EpisodeSource, Progress, check_shard, run_shard
from lanro.collect.ray_backend import run_shards_ray
from lanro.datasets.episode import EpisodeRecord
from lanro.datasets.errors import DatasetError
from lanro.datasets.provenance import Environment, dataset_metadata
from lanro.datasets.schema import Shapes
from lanro.datasets.writer import DatasetWriter, check_new_dataset
from lanro.env import Mode, ObservationLayout
from lanro.env.robot import ACTION_SIZE
from lanro.runtime.cluster import check_backend, ray_session
from lanro.runtime.shards import load_shard, shard_is_intact, shard_path
from lanro.runtime.worker_loop import serve, start_workers, stop_workers

STATE_FILE = "collect.json"


@dataclass
class Summary:
    """What a collection produced, for the closing report."""

    path: Path
    fingerprint: str
    episodes: int = 0
    frames: int = 0
    successes: int = 0
    signals: int = 0
    instructions: set[str] = field(default_factory=set)
    seconds: float = 0.0
    resumed_shards: int = 0
    damaged_shards: int = 0

    def add(self, record: EpisodeRecord) -> None:
        """Count one written episode."""
        self.episodes += 1
        self.frames += record.length
        self.successes += record.is_success
        self.signals += record.hindsight_step >= 0
        self.instructions.add(record.instruction)

    def report(self, vocabulary_instructions: int) -> str:
        """A one-paragraph summary."""
        rate = self.successes / max(self.episodes, 1)
        signal_rate = self.signals / max(self.episodes, 1)
        resumed = (
            f" ({self.resumed_shards} shards kept from the interrupted run)" if self.resumed_shards else ""
        )
        if self.damaged_shards:
            resumed += f" ({self.damaged_shards} damaged shards rolled out again)"
        return (
            f"Collected {self.episodes} episodes ({self.frames} frames) in {self.seconds:.1f} s{resumed}: "
            f"success rate {rate:.1%}, expert signal in {signal_rate:.1%} of episodes, "
            f"{len(self.instructions)} of {vocabulary_instructions} instructions seen. "
            f"Dataset {self.fingerprint} written to {self.path}"
        )


def partial_dir(out: Path) -> Path:
    """Where an unfinished collection keeps its shards: next to ``out`` (same filesystem)."""
    return out.parent / f".{out.name}.partial"


def shard_plan(episodes: int, shard_size: int) -> list[tuple[int, int]]:
    """(first episode, count) of every shard."""
    return [(first, min(shard_size, episodes - first)) for first in range(0, episodes, shard_size)]


def default_shard_size(episodes: int) -> int:
    """Small enough to spread over workers and lose little on a crash, large enough to amortise."""
    return max(5, min(100, -(-episodes // 16)))


def _worker(config: dict, directory: str, tasks: mp.Queue, events: mp.Queue, parent: int) -> None:
    """Worker process: own env, shards from ``tasks`` until a sentinel or until the parent is gone."""
    os.environ.setdefault("OMP_NUM_THREADS", "1")
    source = EpisodeSource(CollectConfig.from_dict(config))

    def handle(task: tuple[int, int]) -> None:
        first, count = task
        run_shard(source, Path(directory), first, count, lambda ok, sig: events.put(("episode", ok, sig)))
        events.put(("shard", first, count))

    try:
        serve(tasks, events, parent, handle)
    finally:
        source.close()


def run_shards(
    config: CollectConfig,
    directory: Path,
    todo: list[tuple[int, int]],
    workers: int,
    progress: Progress,
    on_shard: Callable[[int], None],
) -> None:
    """Roll out every shard in ``todo`` with ``workers`` processes (in-process for one); ``on_shard``
    receives the first episode index of each shard once it is saved."""
    if not todo:
        return
    if workers == 1:
        source = EpisodeSource(config)
        try:
            for first, count in todo:
                run_shard(source, directory, first, count, progress)
                on_shard(first)
        finally:
            source.close()
        return
    context = mp.get_context("spawn")
    tasks, events = context.Queue(), context.Queue()
    for task in todo:
        tasks.put(task)
    processes = [
        context.Process(
            target=_worker, args=(config.to_dict(), str(directory), tasks, events, os.getpid()), daemon=True
        )
        for _ in range(min(workers, len(todo)))
    ]
    for _ in processes:
        tasks.put(None)
    start_workers(processes)
    remaining = len(todo)
    interrupted = True
    try:
        while remaining:
            try:
                kind, a, *rest = events.get(timeout=5.0)
            except queue.Empty:
                if not any(p.is_alive() for p in processes):
                    raise RuntimeError(
                        "every collection worker stopped before the shards were done"
                    ) from None
                continue
            if kind == "episode":
                progress(a, rest[0])
            elif kind == "shard":
                remaining -= 1
                on_shard(a)
            elif kind == "oserror":  # a worker could not save its shard: the full disk, named
                raise OSError(*a)
            else:
                raise RuntimeError(f"a collection worker failed: {a}")
        interrupted = False
    finally:
        stop_workers(processes, interrupted, (tasks, events))


def collection_metadata(config: CollectConfig) -> dict:
    """meta/lanro.json for a collected dataset."""
    environment = Environment.build(config.env_id, config.env_kwargs(), config.mode, config.num_objects)
    source = {
        "kind": "collect",
        "policy": config.policy,
        "policy_kwargs": config.policy_kwargs(),
        "seed": config.seed,
        "episodes": config.episodes,
        "episode_seeds": "SeedSequence([seed, episode_index]).generate_state(1, uint32)",
        "camera": config.camera,
    }
    return dataset_metadata(environment, source, "lanro-collect", config=config.to_dict())


def _saved_state(state_file: Path) -> dict:
    """The interrupted collection's recorded arguments and shard size."""
    try:
        state = json.loads(state_file.read_text(encoding="utf-8"))
        if not isinstance(state, dict) or not isinstance(state.get("config"), dict):
            raise ValueError("not an object with a config")
        if not isinstance(state.get("shard_size"), int) or state["shard_size"] < 1:
            raise ValueError("no valid shard size")
    except (OSError, UnicodeDecodeError, ValueError) as error:
        raise DatasetError(
            f"{state_file} is damaged ({error}): pass --overwrite instead of --resume to start the "
            "collection over"
        ) from None
    return state


def prepare(out: Path, config: CollectConfig, resume: bool, overwrite: bool) -> tuple[Path, int]:
    """Check ``out`` and the interrupted-run directory; return (shard directory, shard size).

    Call while holding the lock of the shard directory. Without ``resume``, an interrupted run that
    saved no shard yet is nothing to keep: it is started over without asking. With ``resume``, a
    collection that recorded its arguments continues from its saved shards, or from its first
    episode when it was stopped before any; its state is never removed.
    """
    work = partial_dir(out)
    if resume and overwrite:
        raise ValueError("--resume and --overwrite exclude each other: resume keeps the saved shards")
    check_new_dataset(out, overwrite)
    state_file = work / STATE_FILE
    saved = work.is_dir() and any((work / "shards").glob("*.npz"))
    if resume and (saved or state_file.is_file()):
        state = _saved_state(state_file)
        if state["config"] != config.to_dict():
            changed = sorted(k for k, v in config.to_dict().items() if state["config"].get(k) != v)
            raise DatasetError(
                f"{out}: the interrupted collection used other arguments ({', '.join(changed)}); "
                f"rerun with the same arguments to resume, or pass --overwrite to start over"
            )
        (work / "shards").mkdir(exist_ok=True)
        return work, int(state["shard_size"])
    if saved and not overwrite:
        raise DatasetError(
            f"an interrupted collection for {out} exists ({work}): "
            "pass --resume to finish it or --overwrite to start over"
        )
    if resume:
        raise DatasetError(
            f"nothing to resume for {out}: no interrupted collection at {work}; rerun the command "
            "without --resume"
        )
    if work.exists() or work.is_symlink():
        if work.is_symlink() or not work.is_dir():
            raise DatasetError(f"{work} is not a collection's shard directory: remove it and rerun")
        shutil.rmtree(work)
    (work / "shards").mkdir(parents=True)
    shard_size = default_shard_size(config.episodes)
    replace_file(
        state_file,
        json.dumps({"config": config.to_dict(), "shard_size": shard_size}, indent=2).encode("utf-8"),
    )
    return work, shard_size


def collect(
    config: CollectConfig,
    out: str | Path,
    workers: int | None = 1,
    resume: bool = False,
    overwrite: bool = False,
    progress: Progress | None = None,
    backend: str = "local",
    address: str | None = None,
) -> Summary:
    """Collect ``config.episodes`` episodes into a new dataset at ``out`` and return the summary.

    ``backend`` "local" rolls out in ``workers`` processes of this machine; "ray" on Ray actors at
    ``address`` (``workers`` of them, default one per cluster CPU). Both give the same dataset.
    """
    check_backend(backend)
    if backend == "local" and workers is None:
        workers = 1
    if workers is not None and workers < 1:
        raise ValueError(f"workers={workers}: use at least one worker")
    out = Path(out)
    EpisodeSource(config).close()  # the env and policy can be built: a bad checkpoint fails here
    with locking.exclusive(partial_dir(out), "a collection", shown=out):
        if backend == "ray":  # reach the cluster before anything is written
            with ray_session(address, num_cpus=workers):
                return _collect(config, out, workers, resume, overwrite, progress, backend, address)
        return _collect(config, out, workers, resume, overwrite, progress, backend, address)


def _collect(
    config: CollectConfig,
    out: Path,
    workers: int | None,
    resume: bool,
    overwrite: bool,
    progress: Progress | None,
    backend: str,
    address: str | None,
) -> Summary:
    start = time.perf_counter()
    work = partial_dir(out)
    existed = work.exists() or work.is_symlink()
    try:
        work, shard_size = prepare(out, config, resume, overwrite)
        return _collect_into(
            config, out, work, shard_size, workers, overwrite, progress, backend, address, start
        )
    except BaseException:
        # a resume keeps the state it continues from; a fresh start that saved no shard leaves nothing
        ours = work.is_dir() and not work.is_symlink() and (not existed or (work / STATE_FILE).is_file())
        if ours and not resume and not any((work / "shards").glob("*.npz")):
            shutil.rmtree(work, ignore_errors=True)
        raise


def _collect_into(
    config: CollectConfig,
    out: Path,
    work: Path,
    shard_size: int,
    workers: int | None,
    overwrite: bool,
    progress: Progress | None,
    backend: str,
    address: str | None,
    start: float,
) -> Summary:
    shards = work / "shards"
    plan = shard_plan(config.episodes, shard_size)
    damaged = [
        f for f, _ in plan if shard_path(shards, f).exists() and not shard_is_intact(shard_path(shards, f))
    ]
    for first in damaged:  # damaged or edited since it was saved: roll it out again
        shard_path(shards, first).unlink()
    todo = [(first, count) for first, count in plan if not shard_is_intact(shard_path(shards, first))]
    summary = Summary(
        path=out, fingerprint="", resumed_shards=len(plan) - len(todo), damaged_shards=len(damaged)
    )
    shapes = Shapes(
        state=ObservationLayout(Mode.parse(config.mode), config.num_objects).size,
        action=ACTION_SIZE,
        images=((config.camera, config.camera_height, config.camera_width),) if config.camera else (),
        objects=True,
    )
    with DatasetWriter(out, shapes, collection_metadata(config), overwrite=overwrite) as writer:
        ready = {first for first, _ in plan if shard_is_intact(shard_path(shards, first))}
        written = 0

        def write_ready(first: int | None = None) -> None:
            """Append, in episode order, every shard whose predecessors are all written."""
            nonlocal written
            if first is not None:
                ready.add(first)
            while written < len(plan) and plan[written][0] in ready:
                shard_first, count = plan[written]
                records = load_shard(shard_path(shards, shard_first))
                check_shard(records, config, shard_first, count)
                for record in records:
                    writer.add(record)
                    summary.add(record)
                written += 1

        write_ready()  # shards kept from an interrupted run
        report = progress or (lambda ok, sig: None)
        if backend == "ray":
            run_shards_ray(config, shards, todo, workers, report, write_ready, address)
        else:
            run_shards(config, shards, todo, workers, report, write_ready)
        if written != len(plan):
            raise RuntimeError(f"only {written} of {len(plan)} shards were collected")
        writer.close()
        summary.fingerprint = writer.fingerprint
    shutil.rmtree(work, ignore_errors=True)
    summary.seconds = time.perf_counter() - start
    return summary
