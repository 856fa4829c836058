"""Rollout worker processes for the online trainer: each owns an environment and a copy of the actor,
receives the current weights and a list of (episode index, seed), and returns the recorded episodes.

Episodes depend only on their seed and the weights they were given, so the trainer's results do not
depend on how episodes are spread over workers or on timing.
"""

from __future__ import annotations

import multiprocessing as mp
import os
import queue

import torch

from lanro.agent.lcsac import Sizes
from lanro.agent.policy import PolicySnapshot
from lanro.datasets.episode import EpisodeRecord
from lanro.env import LanroEnv
from lanro.runtime.rollout import rollout
from lanro.runtime.worker_loop import serve, start_workers, stop_workers

RESULT_TIMEOUT_S = 600.0


def run_episodes(
    env: LanroEnv,
    snapshot: PolicySnapshot,
    sizes: Sizes,
    one_hot: bool,
    jobs: list[tuple[int, int]],
    deterministic: bool,
) -> list[tuple[int, EpisodeRecord]]:
    """Roll out ``jobs`` (episode index, seed) with the snapshot's policy."""
    policy = snapshot.policy(sizes, one_hot, deterministic)
    return [(index, rollout(env, policy, seed)) for index, seed in jobs]


def _worker(
    env_kwargs: dict, sizes: dict, one_hot: bool, tasks: mp.Queue, results: mp.Queue, parent: int
) -> None:
    torch.set_num_threads(1)
    env = LanroEnv(**env_kwargs)
    shapes = Sizes(**sizes)
    try:
        serve(
            tasks,
            results,
            parent,
            lambda task: results.put(("ok", run_episodes(env, task[0], shapes, one_hot, task[1], task[2]))),
        )
    finally:
        env.close()


class RolloutWorkers:
    """``count`` worker processes (0: roll out in this process)."""

    def __init__(self, count: int, env_kwargs: dict, sizes: Sizes, one_hot: bool) -> None:
        self.count, self.env_kwargs, self.sizes, self.one_hot = count, env_kwargs, sizes, one_hot
        self._local_env = LanroEnv(**env_kwargs) if count == 0 else None
        context = mp.get_context("spawn")
        self._results = context.Queue() if count else None
        self._tasks = [context.Queue() for _ in range(count)]
        self._processes = [
            context.Process(
                target=_worker,
                args=(env_kwargs, sizes.__dict__, one_hot, self._tasks[i], self._results, os.getpid()),
                daemon=True,
            )
            for i in range(count)
        ]
        start_workers(self._processes)

    def run(
        self, snapshot: PolicySnapshot, jobs: list[tuple[int, int]], deterministic: bool = False
    ) -> list[EpisodeRecord]:
        """Roll out every job, spread round-robin over the workers; records come back in job order."""
        if self.count == 0:
            done = run_episodes(self._local_env, snapshot, self.sizes, self.one_hot, jobs, deterministic)
            return [record for _, record in done]
        shares = [jobs[i :: self.count] for i in range(self.count)]
        busy = 0
        for task_queue, share in zip(self._tasks, shares, strict=True):
            if share:
                task_queue.put((snapshot, share, deterministic))
                busy += 1
        collected: dict[int, EpisodeRecord] = {}
        for _ in range(busy):
            try:
                status, payload = self._results.get(timeout=RESULT_TIMEOUT_S)
            except queue.Empty:
                raise RuntimeError("a rollout worker stopped answering") from None
            if status != "ok":
                raise RuntimeError(f"a rollout worker failed: {payload}")
            collected.update(payload)
        return [collected[index] for index, _ in jobs]

    def close(self, interrupted: bool = False) -> None:
        """Stop the workers: when they are done with their episodes, or at once when ``interrupted``."""
        if not interrupted:
            for task_queue in self._tasks:
                task_queue.put(None)
        queues = [*self._tasks, self._results] if self._results is not None else []
        stop_workers(self._processes, interrupted, queues)
        if self._local_env is not None:
            self._local_env.close()

    def __enter__(self) -> RolloutWorkers:
        return self

    def __exit__(self, exc_type, exc, traceback) -> None:
        self.close(interrupted=exc_type is not None)
