"""HEIR on hand-built episodes: which transitions, which rewards, copies not views, gating."""

import numpy as np
import pytest

from lanro.datasets.episode import EpisodeRecord
from lanro.hindsight.records import Hindsight, relabelled_record
from lanro.hindsight.relabelling import REWARD_ACHIEVED, REWARD_OTHER, RelabelConfig
from lanro.relabel.heir import expert_hindsight

GOAL = np.array([8, 7, 5, 6])  # "touch the red square" in the Default vocabulary
HINDSIGHT = np.array([8, 7, 1, 6])  # "touch the blue square"


def hand_built(length=6, signal_step=2):
    """An episode whose state i is filled with the value i, with the expert signal at ``signal_step``."""
    hindsight = np.zeros(length, dtype=bool)
    tokens = np.zeros((length, 4), dtype=np.int64)
    if signal_step is not None:
        hindsight[signal_step] = True
        tokens[signal_step] = HINDSIGHT
    steps = np.arange(length, dtype=np.float32)
    return EpisodeRecord(
        seed=42,
        instruction="touch the red square",
        instruction_tokens=GOAL.copy(),
        states=np.repeat(steps[:, None], 5, axis=1),
        next_states=np.repeat(steps[:, None] + 1, 5, axis=1),
        actions=np.repeat(steps[:, None], 3, axis=1),
        rewards=np.full(length, -1.0, dtype=np.float32),
        terminated=np.zeros(length, dtype=bool),
        truncated=np.arange(length) == length - 1,
        success=np.zeros(length, dtype=bool),
        wrong_contact=hindsight.copy(),
        hindsight=hindsight,
        hindsight_tokens=tokens,
        hindsight_instruction="touch the blue square" if signal_step is not None else "",
    )


def test_final_relabels_the_signal_step_and_predecessors_with_the_new_goal():
    source = hand_built(signal_step=3)
    hindsight = expert_hindsight(source, 0)
    assert hindsight.step == 3 and hindsight.instruction == "touch the blue square"
    record = relabelled_record(source, 7, hindsight, "heir", RelabelConfig(strategy="final", k=2))
    assert record.source_steps.tolist() == [1, 2, 3]
    assert record.states[:, 0].tolist() == [1, 2, 3]
    assert record.next_states[:, 0].tolist() == [2, 3, 4]
    np.testing.assert_array_equal(record.rewards, np.array([-0.9, -0.9, 0.0], dtype=np.float32))
    assert record.success.tolist() == [False, False, True]
    assert not record.terminated.any()
    assert record.instruction == "touch the blue square"
    np.testing.assert_array_equal(record.instruction_tokens, HINDSIGHT)
    assert record.method == "heir" and record.source_episode == 7 and record.seed == 42


def test_signal_at_the_last_step_under_future():
    source = hand_built(length=6, signal_step=5)
    record = relabelled_record(
        source, 0, expert_hindsight(source, 0), "heir", RelabelConfig(strategy="future", k=2)
    )
    assert record.source_steps.tolist() == [5]
    assert record.rewards.tolist() == [0.0] and record.truncated.tolist() == [True]


def test_signal_at_step_zero_under_episode():
    source = hand_built(length=6, signal_step=0)
    record = relabelled_record(
        source, 0, expert_hindsight(source, 0), "heir", RelabelConfig(strategy="episode")
    )
    assert record.source_steps.tolist() == [0] and record.rewards.tolist() == [0.0]


def test_terminate_on_success_ends_only_the_achieving_transition():
    source = hand_built(signal_step=3)
    config = RelabelConfig(strategy="final", k=2)
    record = relabelled_record(
        source, 0, expert_hindsight(source, 0), "heir", config, terminate_on_success=True
    )
    assert record.terminated.tolist() == [False, False, True]


def test_the_source_is_never_modified():
    source = hand_built(signal_step=2)
    before = {name: getattr(source, name).copy() for name in ("states", "next_states", "actions", "rewards")}
    record = relabelled_record(source, 0, expert_hindsight(source, 0), "heir", RelabelConfig(k=3))
    record.states[:] = -5
    record.rewards[:] = 9
    record.actions[:] = 7
    for name, values in before.items():
        np.testing.assert_array_equal(getattr(source, name), values)
    assert source.instruction == "touch the red square"


def test_parameters_change_rewards():
    source = hand_built(signal_step=2)
    config = RelabelConfig(strategy="final", k=1, reward_achieved=1.0, reward_other=-0.5)
    record = relabelled_record(source, 0, expert_hindsight(source, 0), "heir", config)
    assert record.rewards.tolist() == [-0.5, 1.0]


def test_no_signal_gives_no_hindsight():
    assert expert_hindsight(hand_built(signal_step=None), 0) is None


def test_gating_keeps_about_the_given_fraction_and_is_seeded():
    source = hand_built(signal_step=2)
    kept = [expert_hindsight(source, i, hindsight_prob=0.25, seed=1) is not None for i in range(2000)]
    assert 0.21 < np.mean(kept) < 0.29
    again = [expert_hindsight(source, i, hindsight_prob=0.25, seed=1) is not None for i in range(2000)]
    assert kept == again
    other = [expert_hindsight(source, i, hindsight_prob=0.25, seed=2) is not None for i in range(2000)]
    assert kept != other
    assert expert_hindsight(source, 0, hindsight_prob=0.0) is None
    with pytest.raises(ValueError, match="hindsight-prob"):
        expert_hindsight(source, 0, hindsight_prob=1.5)


def test_selection_depends_on_the_episode_and_seed_only():
    source = hand_built(length=50, signal_step=4)
    hindsight = Hindsight(step=4, instruction="touch the blue square", tokens=HINDSIGHT)
    config = RelabelConfig("future", k=2, seed=3)
    picks = {tuple(relabelled_record(source, i, hindsight, "heir", config).source_steps) for i in range(40)}
    assert len(picks) > 20
    first = relabelled_record(source, 5, hindsight, "heir", config).source_steps
    np.testing.assert_array_equal(first, relabelled_record(source, 5, hindsight, "heir", config).source_steps)


def test_the_default_relabels_the_whole_approach_up_to_the_signal_step():
    """lanro-relabel's default (final, k = 50): every step from the episode's start to its signal step,
    the approach to the object touched, with the achieved reward at the signal step only."""
    source = hand_built(length=50, signal_step=6)
    record = relabelled_record(source, 0, expert_hindsight(source, 0), "heir", RelabelConfig())
    assert record.source_steps.tolist() == list(range(7))
    np.testing.assert_array_equal(record.rewards, np.float32([REWARD_OTHER] * 6 + [REWARD_ACHIEVED]))
