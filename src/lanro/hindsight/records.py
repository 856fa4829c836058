"""Turn one source episode and a hindsight instruction into a new episode of relabelled transitions
(the dataset caller of :mod:`lanro.hindsight.relabelling`).

Both HEIR and HIPSS end here; they differ only in where the instruction and the step come from. The
source record is never modified: every array of the result is a fresh copy.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from lanro.datasets.episode import EpisodeRecord
from lanro.hindsight.relabelling import (
    STEPS_STREAM,
    RelabelConfig,
    episode_rng,
    goal_holds,
    relabel_outcome,
    select_steps,
)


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
    success flag follow the hindsight goal (success at the achieving step, and under the ``held`` rule
    wherever the goal's object is touched again, see :func:`held_steps`). ``terminated`` marks those
    steps only when the environment ends episodes on success, as the source env would have.
    """
    rng = episode_rng(config.seed, source_index, STEPS_STREAM)
    steps = select_steps(config.strategy, hindsight.step, source.length, config.k, rng)
    holds = held_steps(source, hindsight, steps) if config.reward_rule == "held" else None
    outcome = relabel_outcome(steps, hindsight.step, config, terminate_on_success, holds)
    return EpisodeRecord(
        seed=source.seed,
        instruction=hindsight.instruction,
        instruction_tokens=np.array(hindsight.tokens, dtype=np.int64),
        states=source.states[steps].copy(),
        next_states=source.next_states[steps].copy(),
        actions=source.actions[steps].copy(),
        rewards=outcome.rewards,
        terminated=outcome.terminated,
        truncated=source.truncated[steps].copy(),
        success=outcome.success,
        wrong_contact=source.wrong_contact[steps].copy(),
        hindsight=source.hindsight[steps].copy(),
        hindsight_tokens=source.hindsight_tokens[steps].copy(),
        hindsight_instruction=source.hindsight_instruction,
        images={name: frames[steps].copy() for name, frames in source.images.items()},
        method=method,
        source_episode=source_index,
        source_steps=steps,
        achieved_objects=None if source.achieved_objects is None else source.achieved_objects[steps].copy(),
        wrong_objects=None if source.wrong_objects is None else source.wrong_objects[steps].copy(),
    )


class ObjectsNotRecorded(ValueError):
    """The ``held`` reward rule needs the per-step objects an episode achieved, which it lacks."""


def held_steps(source: EpisodeRecord, hindsight: Hindsight, steps: np.ndarray) -> np.ndarray:
    """Which of ``steps`` satisfy the hindsight goal as well: the object touched at the hindsight step
    (the one its instruction names) is touched there with the scene undisturbed, as recorded."""
    if source.achieved_objects is None or source.wrong_objects is None:
        raise ObjectsNotRecorded(
            f"episode with seed {source.seed} does not record the objects each step achieved"
        )
    named = int(source.wrong_objects[hindsight.step])
    return goal_holds(source.achieved_objects[steps], named)
