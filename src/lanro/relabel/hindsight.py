"""Turn one source episode and a hindsight instruction into a new episode of relabelled transitions.

Both HEIR and HIPSS end here; they differ only in where the instruction and the step come from. The
source record is never modified: every array of the result is a fresh copy.
"""

from __future__ import annotations

from dataclasses import asdict, dataclass

import numpy as np

from lanro.datasets.episode import EpisodeRecord
from lanro.relabel.strategies import (
    DEFAULT_K,
    REWARD_ACHIEVED,
    REWARD_OTHER,
    Strategy,
    relabel_rewards,
    select_steps,
)

GATE_STREAM, STEPS_STREAM = 0, 1  # independent random streams per episode


@dataclass(frozen=True)
class RelabelConfig:
    """How hindsight transitions are chosen and rewarded (SPEC §2); all of it goes into provenance."""

    strategy: Strategy = Strategy.FUTURE
    k: int = DEFAULT_K
    reward_achieved: float = REWARD_ACHIEVED
    reward_other: float = REWARD_OTHER
    seed: int = 0

    def __post_init__(self) -> None:
        object.__setattr__(self, "strategy", Strategy.parse(self.strategy))
        if self.k < 1:
            raise ValueError(f"--k must be at least 1, got {self.k}")

    def as_dict(self) -> dict:
        """JSON-ready parameters."""
        return {**asdict(self), "strategy": self.strategy.value}


def episode_rng(seed: int, episode_index: int, stream: int) -> np.random.Generator:
    """A generator that depends only on (seed, episode, stream): results do not depend on order."""
    return np.random.default_rng([seed, episode_index, stream])


@dataclass(frozen=True)
class Hindsight:
    """What an episode achieved instead: the instruction and the transition that achieved it."""

    step: int
    instruction: str
    tokens: np.ndarray  # (4,) int64


def relabelled_record(
    source: EpisodeRecord,
    source_index: int,
    hindsight: Hindsight,
    method: str,
    config: RelabelConfig,
    terminate_on_success: bool = False,
) -> EpisodeRecord:
    """The relabelled transitions of ``source`` as a new episode record (provenance filled in).

    States, actions and next states are copied from the chosen steps; the instruction, reward and
    success flag follow the hindsight goal (success only at the achieving step). ``terminated`` marks
    that step only when the environment ends episodes on success, as the source env would have.
    """
    rng = episode_rng(config.seed, source_index, STEPS_STREAM)
    steps = select_steps(config.strategy, hindsight.step, source.length, config.k, rng)
    achieved = steps == hindsight.step
    return EpisodeRecord(
        seed=source.seed,
        instruction=hindsight.instruction,
        instruction_tokens=np.array(hindsight.tokens, dtype=np.int64),
        states=source.states[steps].copy(),
        next_states=source.next_states[steps].copy(),
        actions=source.actions[steps].copy(),
        rewards=relabel_rewards(steps, hindsight.step, config.reward_achieved, config.reward_other),
        terminated=achieved & terminate_on_success,
        truncated=source.truncated[steps].copy(),
        success=achieved.copy(),
        wrong_contact=source.wrong_contact[steps].copy(),
        hindsight=source.hindsight[steps].copy(),
        hindsight_tokens=source.hindsight_tokens[steps].copy(),
        hindsight_instruction=source.hindsight_instruction,
        images={name: frames[steps].copy() for name, frames in source.images.items()},
        method=method,
        source_episode=source_index,
        source_steps=steps,
    )
