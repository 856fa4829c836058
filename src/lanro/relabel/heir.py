"""HEIR: hindsight instructions from the expert signal recorded in a dataset (SPEC §2)."""

from __future__ import annotations

from lanro.datasets.episode import NO_STEP, EpisodeRecord
from lanro.relabel.hindsight import GATE_STREAM, Hindsight, episode_rng


def expert_hindsight(
    record: EpisodeRecord, episode_index: int, hindsight_prob: float = 1.0, seed: int = 0
) -> Hindsight | None:
    """The expert's hindsight instruction of an episode, or None when it gave none.

    ``hindsight_prob`` < 1 keeps each recorded signal with that probability (decided per episode from
    ``seed``), reproducing the paper's 25 % gating from a dataset recorded with every signal.
    """
    if not 0.0 <= hindsight_prob <= 1.0:
        raise ValueError(f"--hindsight-prob must be in [0, 1], got {hindsight_prob}")
    step = record.hindsight_step
    if step == NO_STEP:
        return None
    if hindsight_prob < 1.0 and episode_rng(seed, episode_index, GATE_STREAM).random() >= hindsight_prob:
        return None
    return Hindsight(
        step=step, instruction=record.hindsight_instruction, tokens=record.hindsight_tokens[step]
    )
