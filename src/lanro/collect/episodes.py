"""The episodes of a collection: one env and policy (:class:`EpisodeSource`) roll out episode ``i`` of a
config from its seed alone, and :func:`run_shard` saves a run of them as one shard. Local worker
processes and Ray actors both use it, so both backends give the same shards."""

from __future__ import annotations

from collections.abc import Callable
from pathlib import Path

from lanro.collect.config import CHECKPOINT_POLICY, CollectConfig
from lanro.datasets.episode import EpisodeRecord
from lanro.datasets.errors import DatasetError
from lanro.env import LanroEnv
from lanro.env.policies import make_policy
from lanro.runtime.rollout import rollout
from lanro.runtime.seeds import episode_seed
from lanro.runtime.shards import save_shard, shard_path

Progress = Callable[[bool, bool], None]  # called per finished episode with (success, expert signal)


def checkpoint_policy(path: str, env: LanroEnv):
    """A trained LCSAC policy (stochastic, seeded per episode) that reads this env's instructions."""
    # imported here, not at the top: collecting with a scripted policy never loads torch
    from lanro.agent.checkpoint import AgentCheckpointError, load_agent
    from lanro.agent.policy import AgentPolicy, MappedPolicy, VocabularyMapping
    from lanro.runtime.run_dir import resolve_checkpoint

    agent, meta = load_agent(resolve_checkpoint(path))
    if agent.sizes.observation != env.layout.size:
        raise AgentCheckpointError(
            f"the checkpoint {path} expects {agent.sizes.observation} observation values, this mode gives "
            f"{env.layout.size}: collect in the mode and object count it was trained with"
        )
    mapping = VocabularyMapping(env.language.vocabulary, meta["vocabulary"], env.language.mode)
    return MappedPolicy(AgentPolicy(agent.actor, agent.normaliser, deterministic=False), mapping)


class EpisodeSource:
    """One env and policy, rolling out episodes of a config by index."""

    def __init__(self, config: CollectConfig) -> None:
        self.config = config
        self.env = LanroEnv(**config.env_kwargs())
        if config.policy == CHECKPOINT_POLICY:
            self.policy = checkpoint_policy(config.checkpoint, self.env)
        else:
            self.policy = make_policy(
                config.policy, self.env.layout, self.env.language, **config.policy_kwargs()
            )

    def episode(self, index: int) -> EpisodeRecord:
        """Episode ``index`` of the collection (its seed depends on the index alone)."""
        return rollout(
            self.env, self.policy, episode_seed(self.config.seed, index), camera=self.config.camera
        )

    def close(self) -> None:
        """Free the env."""
        self.env.close()


def check_shard(records: list[EpisodeRecord], config: CollectConfig, first: int, count: int) -> None:
    """Raise DatasetError unless a shard holds episodes ``first .. first + count - 1`` of ``config``."""
    seeds = [record.seed for record in records]
    if seeds != [episode_seed(config.seed, index) for index in range(first, first + count)]:
        raise DatasetError(
            f"the saved shard of episodes {first}-{first + count - 1} holds other episodes: "
            "pass --overwrite to start the collection over"
        )
    if any(record.achieved_objects is None for record in records):
        raise DatasetError(
            f"the saved shard of episodes {first}-{first + count - 1} was rolled out by a toolkit version "
            "that did not record the objects each step achieved: pass --overwrite to start the "
            "collection over"
        )


def run_shard(source: EpisodeSource, directory: Path, first: int, count: int, progress: Progress) -> None:
    """Roll out one shard and save it atomically."""
    records = []
    for index in range(first, first + count):
        record = source.episode(index)
        records.append(record)
        progress(record.is_success, record.hindsight_step >= 0)
    save_shard(shard_path(directory, first), records)
