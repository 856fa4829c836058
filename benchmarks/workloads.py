"""Workloads the benchmarks share."""

from __future__ import annotations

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
