"""Replay strategies on hand-built cases (the off-by-one ends) and as properties."""

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from lanro.hindsight.relabelling import Strategy, candidate_steps, relabel_rewards, select_steps


def rng(seed=0):
    return np.random.default_rng(seed)


def test_final_is_the_signal_step_and_its_k_predecessors():
    assert select_steps(Strategy.FINAL, 10, 50, 2, rng()).tolist() == [8, 9, 10]
    assert select_steps(Strategy.FINAL, 49, 50, 3, rng()).tolist() == [46, 47, 48, 49]


def test_final_at_the_start_has_fewer_predecessors():
    assert select_steps(Strategy.FINAL, 0, 50, 2, rng()).tolist() == [0]
    assert select_steps(Strategy.FINAL, 1, 50, 2, rng()).tolist() == [0, 1]


def test_future_at_the_last_step_has_one_choice():
    assert select_steps(Strategy.FUTURE, 49, 50, 2, rng()).tolist() == [49]
    assert select_steps(Strategy.FUTURE, 48, 50, 2, rng()).tolist() == [48, 49]


def test_future_includes_the_signal_step_but_nothing_before():
    assert candidate_steps(Strategy.FUTURE, 10, 50, 2).tolist() == list(range(10, 50))
    drawn = np.concatenate([select_steps(Strategy.FUTURE, 10, 50, 2, rng(s)) for s in range(300)])
    assert drawn.min() == 10 and drawn.max() == 49


def test_episode_at_step_zero_has_one_choice():
    assert select_steps(Strategy.EPISODE, 0, 50, 2, rng()).tolist() == [0]
    assert candidate_steps(Strategy.EPISODE, 7, 50, 2).tolist() == list(range(8))


def test_one_step_episode():
    for strategy in Strategy:
        assert select_steps(strategy, 0, 1, 2, rng()).tolist() == [0]


def test_rewards_mark_only_the_signal_step():
    rewards = relabel_rewards(np.array([8, 9, 10, 11]), 10)
    assert rewards.dtype == np.float32
    np.testing.assert_array_equal(rewards, np.array([-0.9, -0.9, 0.0, -0.9], dtype=np.float32))
    np.testing.assert_array_equal(relabel_rewards(np.array([3, 5]), 5, achieved=1.0, other=0.0), [0.0, 1.0])


def test_invalid_arguments_are_refused():
    with pytest.raises(ValueError, match="signal step 50"):
        select_steps(Strategy.FUTURE, 50, 50, 2, rng())
    with pytest.raises(ValueError, match="k must be"):
        select_steps(Strategy.FUTURE, 3, 50, 0, rng())
    with pytest.raises(ValueError, match="choose one of future, final, episode"):
        Strategy.parse("past")


@settings(max_examples=300, deadline=None)
@given(
    length=st.integers(1, 60),
    data=st.data(),
    k=st.integers(1, 6),
    strategy=st.sampled_from(list(Strategy)),
    seed=st.integers(0, 2**32 - 1),
)
def test_selection_properties(length, data, k, strategy, seed):
    t = data.draw(st.integers(0, length - 1))
    steps = select_steps(strategy, t, length, k, rng(seed))
    assert steps.dtype == np.int64
    assert np.all(np.diff(steps) > 0), "sorted and distinct"
    assert steps.min() >= 0 and steps.max() < length
    candidates = candidate_steps(strategy, t, length, k)
    assert set(steps.tolist()) <= set(candidates.tolist())
    if strategy is Strategy.FUTURE:
        assert steps.min() >= t and len(steps) == min(k, length - t)
    elif strategy is Strategy.EPISODE:
        assert steps.max() <= t and len(steps) == min(k, t + 1)
    else:
        assert steps[-1] == t and len(steps) == min(k, t) + 1
    np.testing.assert_array_equal(steps, select_steps(strategy, t, length, k, rng(seed)))
    rewards = relabel_rewards(steps, t)
    assert (rewards == 0.0).sum() == int(t in steps)
