"""Collection on a Ray cluster (``lanro-collect --backend ray``).

One actor per worker, each with its own env and policy, rolls out whole shards: the same shards, with
the same per-episode seeds, as the local backend, saved atomically into the collection's shard
directory (which must be on a filesystem every node sees). The driver hands a shard to each idle actor
and writes the shards into the dataset in episode order, so the dataset has the fingerprint of a local
collection with the same arguments.

Failures: an actor whose process dies (a crash, a preempted node) is restarted (up to
``lanro.runtime.cluster.RESTARTS`` times) and its shard rolled out again, and so is a shard whose
saving failed with an ``OSError`` (a shared filesystem's hiccup); a shard file is only ever replaced
whole, by the same episodes, so nothing is duplicated or lost. Any other error inside a shard (a
bug, a bad checkpoint) would fail again: it stops the collection, and ``--resume`` keeps every shard
already saved.
"""

from __future__ import annotations

import os
from collections.abc import Callable
from pathlib import Path

from lanro.collect.config import CollectConfig
from lanro.collect.episodes import EpisodeSource, run_shard
from lanro.runtime.cluster import cluster_cpus, ray_session, restartable_actor, single_threaded_worker


class ShardCollector:
    """A Ray actor: one env and policy, rolling out shards of a collection."""

    def __init__(self, config: dict) -> None:
        single_threaded_worker()
        self.source = EpisodeSource(CollectConfig.from_dict(config))

    def collect(self, directory: str, first: int, count: int) -> list[tuple[bool, bool]]:
        """Roll out and save shard (first, count); return (success, expert signal) per episode."""
        outcomes: list[tuple[bool, bool]] = []
        run_shard(self.source, Path(directory), first, count, lambda ok, sig: outcomes.append((ok, sig)))
        return outcomes

    def pid(self) -> int:
        """The actor's process id (for monitoring)."""
        return os.getpid()


def run_shards_ray(
    config: CollectConfig,
    directory: Path,
    todo: list[tuple[int, int]],
    workers: int | None,
    progress: Callable[[bool, bool], None],
    on_shard: Callable[[int], None],
    address: str | None,
) -> None:
    """Roll out every shard in ``todo`` on Ray actors (``workers`` of them; default: one per cluster
    CPU); ``on_shard`` receives the first episode index of each shard once it is saved."""
    if not todo:
        return
    with ray_session(address, num_cpus=workers) as ray:
        actor_class = restartable_actor(ray, ShardCollector)
        count = min(workers or cluster_cpus(ray), len(todo))
        actors = [actor_class.remote(config.to_dict()) for _ in range(count)]
        queue = list(reversed(todo))
        running = {}

        def submit(actor) -> None:
            first, size = queue.pop()
            call = actor.collect.options(retry_exceptions=[OSError])  # e.g. a shared filesystem hiccup
            running[call.remote(str(directory), first, size)] = (actor, first)

        for actor in actors:
            if queue:
                submit(actor)
        try:
            while running:
                (ready,), _ = ray.wait(list(running), num_returns=1)
                actor, first = running.pop(ready)
                try:
                    outcomes = ray.get(ready)
                except ray.exceptions.RayError as error:
                    raise RuntimeError(
                        f"collecting the shard of episodes from {first} failed on Ray: {error}"
                    ) from None
                for success, signal in outcomes:
                    progress(success, signal)
                on_shard(first)
                if queue:
                    submit(actor)
        finally:
            for actor in actors:
                ray.kill(actor)
