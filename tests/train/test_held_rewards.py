"""The ``held`` reward rule of online relabelling: a relabelled goal is rewarded wherever the environment
itself would reward it, checked against real PyBullet episodes replayed with the relabelled goal."""

import dataclasses

import numpy as np
import pytest

from lanro.env import LanroEnv
from lanro.env.policies import WrongObjectPolicy
from lanro.hindsight.relabelling import REWARD_ACHIEVED, REWARD_OTHER, RelabelConfig, Strategy
from lanro.runtime.rollout import rollout
from lanro.train.replay import EpisodeReplay, HindsightSampling


def wrong_object_episodes(env: LanroEnv, count: int):
    """Episodes of the wrong-object policy that carry the expert signal, each with its env seed."""
    policy = WrongObjectPolicy(env.layout, env.language)
    records = []
    for seed in range(40):
        record = rollout(env, policy, seed=seed)
        if record.hindsight_step >= 0:
            records.append(record)
        if len(records) == count:
            break
    return records


def env_rewards_for(env: LanroEnv, record, goal: int) -> np.ndarray:
    """The rewards the environment gives the recorded actions when ``goal`` is the named object (the
    physics does not depend on which object is named)."""
    env.reset(seed=record.seed)
    env.task.episode = dataclasses.replace(env.task.episode, goal_index=goal)
    return np.array([env.step(action)[1] for action in record.actions])


@pytest.fixture(scope="module")
def env():
    environment = LanroEnv("default", hindsight_prob=1.0)
    yield environment
    environment.close()


def test_the_info_names_the_achieved_and_the_wrong_objects(env):
    (record,) = wrong_object_episodes(env, 1)
    step = record.hindsight_step
    named = record.wrong_contact_object
    assert named in (0, 1) and record.wrong_objects[step] == named
    assert (record.wrong_objects >= 0).tolist() == record.wrong_contact.tolist()
    # the named object is achieved exactly where the environment reports success
    env.reset(seed=record.seed)
    goal = env.task.episode.goal_index
    assert ((record.achieved_objects >> goal) & 1).astype(bool).tolist() == record.success.tolist()


def test_held_rewards_are_the_environments_rewards_for_the_relabelled_goal(env):
    records = wrong_object_episodes(env, 3)
    replay = EpisodeReplay(1000, env.layout.size, 3)
    for record in records:
        replay.add(record)
    config = RelabelConfig(Strategy.FUTURE, k=50)  # every step from the signal on
    rows = replay.relabel_rows(replay.hindsight_sources(True, False), config, seed=0)
    held = replay.sample(
        len(rows) * 30,
        np.random.default_rng(0),
        HindsightSampling(dataclasses.replace(config, reward_rule="held"), 1.0, share="fixed"),
        rows,
    )
    signal = replay.sample(
        len(rows) * 30, np.random.default_rng(0), HindsightSampling(config, 1.0, share="fixed"), rows
    )
    held_rewards, signal_rewards = held.reward.numpy(), signal.reward.numpy()
    states = held.state.numpy()
    checked = extra = 0
    for position, record in enumerate(records):
        env_rewards = env_rewards_for(env, record, record.wrong_contact_object)
        signal_step = record.hindsight_step
        for step in range(signal_step, record.length):
            drawn = np.flatnonzero((states == record.states[step]).all(axis=1))
            if not len(drawn):
                continue
            checked += 1
            expected = REWARD_ACHIEVED if step == signal_step or env_rewards[step] == 0 else REWARD_OTHER
            assert np.all(held_rewards[drawn] == expected), (position, step)
            paper = REWARD_ACHIEVED if step == signal_step else REWARD_OTHER
            assert np.all(signal_rewards[drawn] == paper)
            extra += step != signal_step and expected == REWARD_ACHIEVED
    assert checked > 30
    assert extra > 0, "no post-signal step held the relabelled goal: the test checks nothing new"


def test_episodes_without_recorded_objects_keep_the_papers_rule(env):
    (record,) = wrong_object_episodes(env, 1)
    bare = dataclasses.replace(record, achieved_objects=None, wrong_objects=None)
    replay = EpisodeReplay(1000, env.layout.size, 3)
    replay.add(bare)
    config = RelabelConfig(Strategy.FUTURE, k=50)
    rows = replay.relabel_rows(replay.hindsight_sources(True, False), config, seed=0)
    batch = replay.sample(
        500,
        np.random.default_rng(0),
        HindsightSampling(dataclasses.replace(config, reward_rule="held"), 1.0, share="fixed"),
        rows,
    )
    achieved_at = np.flatnonzero(batch.reward.numpy() == REWARD_ACHIEVED)
    assert len(achieved_at) and np.all(
        batch.state.numpy()[achieved_at] == record.states[record.hindsight_step]
    )


def test_an_unknown_reward_rule_is_refused():
    with pytest.raises(ValueError, match="relabel_reward: 'always'"):
        RelabelConfig(reward_rule="always")
