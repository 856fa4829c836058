"""What the writer stores is what the reader returns, for every transition."""

import numpy as np

from lanro.datasets import schema as s
from lanro.datasets.reader import LanroDataset
from lanro.env import LanroEnv
from lanro.env.policies import make_policy
from lanro.runtime.rollout import rollout
from lanro.runtime.seeds import episode_seed
from tests.datasets.conftest import SMALL


def test_episodes_match_a_fresh_rollout_with_the_same_seed(small_dataset):
    ds = LanroDataset(small_dataset)
    env = LanroEnv(**SMALL.env_kwargs())
    policy = make_policy(SMALL.policy, env.layout, env.language, **SMALL.policy_kwargs())
    for index in (0, 5, 11):
        stored = ds.episode(index)
        fresh = rollout(env, policy, episode_seed(SMALL.seed, index))
        assert stored.seed == fresh.seed == ds.episodes["seed"][index]
        assert stored.instruction == fresh.instruction
        for field in (
            "states",
            "next_states",
            "actions",
            "rewards",
            "success",
            "hindsight",
            "hindsight_tokens",
        ):
            np.testing.assert_array_equal(getattr(stored, field), getattr(fresh, field))
        assert stored.hindsight_instruction == fresh.hindsight_instruction
    env.close()


def test_next_state_is_kept_for_every_transition_including_the_last(small_dataset):
    ds = LanroDataset(small_dataset)
    record = ds.episode(2)
    np.testing.assert_array_equal(record.next_states[:-1], record.states[1:])
    assert not np.array_equal(record.next_states[-1], record.states[-1])


def test_columns_transitions_and_episode_facts(small_dataset):
    ds = LanroDataset(small_dataset)
    assert ds.num_episodes == 12 and ds.num_frames == 600 == len(ds)
    state = ds.column(s.STATE)
    assert state.shape == (600, 64) and state.dtype == np.float32
    transitions = ds.transitions()
    assert transitions["instruction"].shape == (600, 4) and transitions["instruction"].dtype == np.int64
    # the 50-step time limit truncates, it never terminates
    assert not transitions["terminated"].any()
    assert transitions["truncated"].sum() == 12
    np.testing.assert_array_equal(np.flatnonzero(transitions["truncated"]) % 50, 49)
    rewards = transitions["reward"]
    np.testing.assert_array_equal(rewards, np.where(transitions["success"], 0.0, -1.0))
    facts = ds.episodes
    for index in range(12):
        record = ds.episode(index)
        assert facts["success"][index] == record.success[-1]
        assert facts["hindsight_step"][index] == record.hindsight_step
        if record.hindsight_step >= 0:
            sentence = record.hindsight_instruction
            assert sentence and sentence != record.instruction
    assert (facts["hindsight_step"] >= 0).any(), "the mixed policy touches wrong objects"
    assert set(ds.tasks) == {ds.episode(i).instruction for i in range(12)}


def test_metadata_names_environment_vocabulary_and_policy(small_dataset):
    ds = LanroDataset(small_dataset)
    content = ds.content
    assert content["env_id"] == "PandaNLReach2ColorShapeHI-v0"
    assert content["env_kwargs"]["hindsight_prob"] == 1.0
    assert content["vocabulary"][0] == "<pad>" and len(content["vocabulary"]) == 17
    assert content["source"]["policy"] == "mixed" and content["source"]["seed"] == 3
    assert ds.meta["created"]["tool"].startswith("lanro ")
    assert list(ds.episodes["mode"]) == ["colorshape"] * 12


def test_stored_fingerprint_matches_the_content(small_dataset):
    ds = LanroDataset(small_dataset)
    assert ds.recompute_fingerprint() == ds.fingerprint
