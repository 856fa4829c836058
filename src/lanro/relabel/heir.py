"""HEIR: hindsight instructions from the expert signal recorded in a dataset (docs/relabelling.md)."""

from __future__ import annotations

from lanro.datasets.episode import NO_STEP, EpisodeRecord
from lanro.hindsight.records import Hindsight
from lanro.hindsight.relabelling import kept_by_gate


def expert_hindsight(
    record: EpisodeRecord, episode_index: int, hindsight_prob: float = 1.0, seed: int = 0
) -> Hindsight | None:
    """The expert's hindsight instruction of an episode, or None when it gave none.

    ``hindsight_prob`` < 1 keeps each recorded signal with that probability (decided per episode from
    ``seed``), reproducing the paper's 25 % gating from a dataset recorded with every signal.
    """
    step = record.hindsight_step
    if not kept_by_gate(seed, episode_index, hindsight_prob) or step == NO_STEP:
        return None
    return Hindsight(
        step=step, instruction=record.hindsight_instruction, tokens=record.hindsight_tokens[step]
    )
