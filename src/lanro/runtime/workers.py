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
from lanro.agent.policy import MappedPolicy, PolicySnapshot, VocabularyMapping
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
    vocabularies: tuple | None = None,
) -> list[tuple[int, EpisodeRecord]]:
    """Roll out ``jobs`` (episode index, seed) with the snapshot's policy; with ``vocabularies`` (the
    policy's vocabulary and the mode) the env's instructions are re-encoded into the policy's words."""
    policy = snapshot.policy(sizes, one_hot, deterministic)
    if vocabularies is not None:
        policy_vocabulary, mode = vocabularies
        policy = MappedPolicy(
            policy, VocabularyMapping(env.language.vocabulary, list(policy_vocabulary), mode)
        )
    return [(index, rollout(env, policy, seed)) for index, seed in jobs]


def _worker(
    env_kwargs: dict,
    sizes: dict,
    one_hot: bool,
    vocabularies: tuple | None,
    tasks: mp.Queue,
    results: mp.Queue,
    parent: int,
) -> None:
    torch.set_num_threads(1)
    env = LanroEnv(**env_kwargs)
    shapes = Sizes(**sizes)

    def answer(task: tuple) -> None:
        snapshot, jobs, deterministic = task
        results.put(("ok", run_episodes(env, snapshot, shapes, one_hot, jobs, deterministic, vocabularies)))

    try:
        serve(tasks, results, parent, answer)
    finally:
        env.close()


class RolloutWorkers:
    """``count`` worker processes (0: roll out in this process); ``vocabularies`` as in
    :func:`run_episodes`."""

    def __init__(
        self, count: int, env_kwargs: dict, sizes: Sizes, one_hot: bool, vocabularies: tuple | None = None
    ) -> None:
        self.count, self.env_kwargs, self.sizes, self.one_hot = count, env_kwargs, sizes, one_hot
        self.vocabularies = vocabularies
        self._local_env = LanroEnv(**env_kwargs) if count == 0 else None
        context = mp.get_context("spawn")
        self._results = context.Queue() if count else None
        self._tasks = [context.Queue() for _ in range(count)]
        self._processes = [
            context.Process(
                target=_worker,
                args=(
                    env_kwargs,
                    sizes.__dict__,
                    one_hot,
                    vocabularies,
                    self._tasks[i],
                    self._results,
                    os.getpid(),
                ),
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
            done = run_episodes(
                self._local_env, snapshot, self.sizes, self.one_hot, jobs, deterministic, self.vocabularies
            )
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
