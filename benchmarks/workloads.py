"""What the benchmarks share: a replay of real episodes, a busy core, and the bootstrap interval."""

from __future__ import annotations

import multiprocessing as mp
import time
from collections.abc import Iterator
from contextlib import contextmanager

import numpy as np

from lanro.env.core import LanroEnv
from lanro.env.policies import RandomPolicy
from lanro.env.robot import ACTION_SIZE
from lanro.runtime.rollout import rollout
from lanro.train.replay import EpisodeReplay


def replay_of_random_episodes(episodes: int) -> EpisodeReplay:
    """A replay buffer of random-policy Default episodes."""
    env = LanroEnv(mode="default")
    records = [rollout(env, RandomPolicy(), seed) for seed in range(episodes)]
    env.close()
    replay = EpisodeReplay(20_000, records[0].states.shape[1], ACTION_SIZE)
    for record in records:
        replay.add(record)
    return replay


def median_interval(values: np.ndarray, resamples: int = 10_000) -> tuple[float, float]:
    """95 % percentile-bootstrap interval of the median of ``values`` (fixed generator)."""
    rng = np.random.default_rng(0)
    medians = np.median(rng.choice(values, size=(resamples, len(values))), axis=1)
    return float(np.quantile(medians, 0.025)), float(np.quantile(medians, 0.975))


def _spin(stop) -> None:
    while not stop.is_set():
        sum(i * i for i in range(10_000))


@contextmanager
def busy_core() -> Iterator[None]:
    """Another process keeps one core busy while the block runs (as rollout workers or other work do)."""
    context = mp.get_context("spawn")
    stop = context.Event()
    process = context.Process(target=_spin, args=(stop,))
    process.start()
    time.sleep(0.5)
    try:
        yield
    finally:
        stop.set()
        process.join()
