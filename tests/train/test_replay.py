"""The episode replay buffer: eviction, uniform sampling, relabelling on copies at sampling time."""

import json

import numpy as np
import pytest
import torch

from lanro.datasets.episode import EpisodeRecord
from lanro.hindsight.relabelling import RelabelConfig, Strategy
from lanro.train.replay import EpisodeReplay, HindsightSampling, load_replay, save_replay

GOAL, HINDSIGHT = np.array([8, 7, 5, 6]), np.array([8, 7, 1, 6])


def episode(value, length=10, signal=None):
    flags = np.zeros(length, dtype=bool)
    tokens = np.zeros((length, 4), dtype=np.int64)
    if signal is not None:
        flags[signal] = True
        tokens[signal] = HINDSIGHT
    column = np.full((length, 4), float(value), dtype=np.float32)
    column[:, 1] = np.arange(length)
    return EpisodeRecord(
        seed=value,
        instruction="touch the red square",
        instruction_tokens=GOAL.copy(),
        states=column,
        next_states=column + 1,
        actions=np.zeros((length, 3), np.float32),
        rewards=np.full(length, -1.0, np.float32),
        terminated=np.zeros(length, bool),
        truncated=np.arange(length) == length - 1,
        success=np.zeros(length, bool),
        wrong_contact=flags.copy(),
        hindsight=flags,
        hindsight_tokens=tokens,
    )


def test_oldest_episodes_are_evicted_first():
    replay = EpisodeReplay(30, 4, 3)
    for value in range(5):
        replay.add(episode(value))
    assert replay.num_episodes == 3 and len(replay) == 30
    held = sorted({int(v) for v in replay.state[:30, 0]})
    assert held == [2, 3, 4]


def test_uniform_sampling_covers_every_transition():
    replay = EpisodeReplay(100, 4, 3)
    for value in range(3):
        replay.add(episode(value))
    batch = replay.sample(6000, np.random.default_rng(0))
    pairs = {(int(s[0]), int(s[1])) for s in batch.state.numpy()}
    assert len(pairs) == 30
    np.testing.assert_array_equal(batch.next_state.numpy(), batch.state.numpy() + 1)


def test_relabelled_samples_are_copies_with_the_hindsight_goal():
    replay = EpisodeReplay(100, 4, 3)
    replay.add(episode(0))
    replay.add(episode(1, signal=6))
    stored_rewards = replay.reward.copy()
    sources = replay.hindsight_sources(use_expert=True, use_predictions=False)
    assert sources[0].tolist() == [1] and sources[1].tolist() == [6]
    config = RelabelConfig(Strategy.FUTURE, k=3)
    rows = replay.relabel_rows(sources, config, seed=0)
    assert len(rows) == 3 and rows.sources == 1 and set(rows.steps.tolist()) <= {6, 7, 8, 9}
    sampling = HindsightSampling(config, ratio=0.25, share="capped")
    batch = replay.sample(400, np.random.default_rng(1), sampling, rows)
    tokens = batch.instruction.numpy()
    relabelled = (tokens == HINDSIGHT).all(axis=1)
    # a quarter of the batch at most, and no more than the 3 relabelled transitions there are
    assert relabelled.sum() == 3 and relabelled[397:].all()
    steps = batch.state.numpy()[relabelled, 1]
    assert set(steps.tolist()) <= set(rows.steps.tolist()) and (batch.state.numpy()[relabelled, 0] == 1).all()
    rewards = batch.reward.numpy()[relabelled]
    np.testing.assert_array_equal(rewards, np.where(steps == 6, 0.0, -0.9).astype(np.float32))
    np.testing.assert_array_equal(replay.reward, stored_rewards)
    assert (replay.instruction[:20] == GOAL).all()


def test_the_relabelled_share_reaches_the_ratio_once_there_are_enough_relabelled_transitions():
    replay = EpisodeReplay(10_000, 4, 3)
    for index in range(60):
        replay.add(episode(index, signal=2))
    rows = replay.relabel_rows(
        replay.hindsight_sources(use_expert=True, use_predictions=False),
        RelabelConfig(Strategy.FUTURE, k=2),
        0,
    )
    assert len(rows) == 120 and rows.sources == 60
    sampling = HindsightSampling(RelabelConfig(Strategy.FUTURE, k=2), ratio=0.25, share="capped")
    small = replay.sample(400, np.random.default_rng(0), sampling, rows)
    assert (small.instruction.numpy() == HINDSIGHT).all(axis=1).sum() == 100  # 25 % of 400 < 120
    large = replay.sample(1024, np.random.default_rng(0), sampling, rows)
    assert (large.instruction.numpy() == HINDSIGHT).all(axis=1).sum() == 120  # capped by the rows


def test_predictions_fill_in_where_the_expert_said_nothing():
    replay = EpisodeReplay(100, 4, 3)
    silent = episode(0)
    silent.wrong_contact[3] = True
    replay.add(silent)
    replay.add(episode(1, signal=6))
    replay.set_predictions([0], np.array([[8, 7, 3, 6]]))
    positions, steps, tokens = replay.hindsight_sources(use_expert=True, use_predictions=True)
    assert positions.tolist() == [0, 1] and steps.tolist() == [3, 6]
    assert tokens.tolist() == [[8, 7, 3, 6], HINDSIGHT.tolist()]
    assert replay.hindsight_sources(use_expert=False, use_predictions=True)[0].tolist() == [0]


def test_save_and_load_round_trip(tmp_path):
    replay = EpisodeReplay(25, 4, 3)
    for value in range(3):
        record = episode(value, signal=2)
        record.achieved_objects = np.arange(10, dtype=np.uint8) % 4
        record.wrong_objects = np.where(record.wrong_contact, 1, -1).astype(np.int8)
        replay.add(record)
    save_replay(replay, tmp_path / "replay")
    loaded = load_replay(tmp_path / "replay")
    assert loaded.starts == replay.starts and loaded.episode_ids == replay.episode_ids
    assert loaded.contact_object == replay.contact_object == [1, 1]
    np.testing.assert_array_equal(loaded.achieved, replay.achieved)
    a = replay.sample(50, np.random.default_rng(3))
    b = loaded.sample(50, np.random.default_rng(3))
    np.testing.assert_array_equal(a.state.numpy(), b.state.numpy())
    loaded.add(episode(9))
    replay.add(episode(9))
    assert loaded.starts == replay.starts


def test_a_replay_saved_before_the_achieved_objects_loads_without_them(tmp_path):
    replay = EpisodeReplay(25, 4, 3)
    replay.add(episode(0, signal=2))
    save_replay(replay, tmp_path / "replay")
    (tmp_path / "replay" / "achieved.npy").unlink()
    index = json.loads((tmp_path / "replay" / "episodes.json").read_text())
    del index["contact_object"]
    (tmp_path / "replay" / "episodes.json").write_text(json.dumps(index))
    loaded = load_replay(tmp_path / "replay")
    assert loaded.contact_object == [-1] and not loaded.achieved.any()


def test_n_step_returns_sum_discounted_rewards_within_the_episode():
    replay = EpisodeReplay(100, 4, 3)
    first, second = episode(0, length=6), episode(1, length=6)
    first.rewards[:] = [-1, -1, 0, -1, 0, -1]
    second.rewards[:] = 0.0  # a different episode: never summed into the first's returns
    replay.add(first)
    replay.add(second)
    gamma = 0.5
    batch = replay.sample(2000, np.random.default_rng(0), n_step=3, gamma=gamma)
    step = batch.state.numpy()[:, 1].astype(int)
    owner = batch.state.numpy()[:, 0].astype(int)
    for row in np.flatnonzero(owner == 0)[:50]:
        t = step[row]
        m = min(3, 6 - t)
        expected = sum(gamma**k * first.rewards[t + k] for k in range(m))
        assert batch.reward[row].item() == pytest.approx(expected)
        assert batch.discount[row].item() == pytest.approx(gamma**m)
        assert batch.next_state[row, 1].item() == t + m  # next state of step t + m - 1 (states + 1)
    assert set(step[owner == 0].tolist()) == set(range(6))
    assert (batch.reward.numpy()[owner == 1] == 0).all()


def test_n_step_returns_stop_at_a_true_termination():
    replay = EpisodeReplay(100, 4, 3)
    ended = episode(0, length=5)
    ended.terminated[2] = True
    replay.add(ended)
    batch = replay.sample(500, np.random.default_rng(0), n_step=4, gamma=0.9)
    step = batch.state.numpy()[:, 1].astype(int)
    for row in np.flatnonzero(step == 0)[:5]:
        assert batch.reward[row].item() == pytest.approx(-1 - 0.9 - 0.81)  # steps 0, 1, 2, then the end
        assert batch.terminated[row].item() == 1.0 and batch.next_state[row, 1].item() == 3


def test_n_step_relabelled_copies_sum_the_relabelled_rewards():
    replay = EpisodeReplay(100, 4, 3)
    replay.add(episode(0, length=10, signal=6))
    config = RelabelConfig(Strategy.FINAL, k=2)  # steps 4, 5, 6: the signal step is the last
    rows = replay.relabel_rows(replay.hindsight_sources(use_expert=True, use_predictions=False), config, 0)
    batch = replay.sample(
        50,
        np.random.default_rng(0),
        HindsightSampling(config, ratio=1.0, share="capped"),
        rows,
        n_step=3,
        gamma=0.5,
    )
    relabelled = (batch.instruction.numpy() == HINDSIGHT).all(axis=1)
    for state, reward in zip(batch.state.numpy()[relabelled], batch.reward.numpy()[relabelled], strict=True):
        t = int(state[1])
        expected = sum(0.5**k * (0.0 if t + k == 6 else -0.9) for k in range(3))
        assert reward == pytest.approx(expected)


def test_one_step_sampling_is_the_plain_transition():
    replay = EpisodeReplay(100, 4, 3)
    replay.add(episode(0))
    one = replay.sample(64, np.random.default_rng(5))
    same = replay.sample(64, np.random.default_rng(5), n_step=1, gamma=0.5)
    assert one.discount is None and same.discount is None
    for name in ("state", "next_state", "reward", "terminated", "instruction"):
        assert torch.equal(getattr(one, name), getattr(same, name))
    np.testing.assert_array_equal(one.next_state.numpy(), one.state.numpy() + 1)


def test_the_fixed_share_draws_the_ratio_however_few_relabelled_transitions_exist():
    replay = EpisodeReplay(100, 4, 3)
    replay.add(episode(0, signal=6))
    config = RelabelConfig(Strategy.FUTURE, k=2)
    rows = replay.relabel_rows(replay.hindsight_sources(use_expert=True, use_predictions=False), config, 0)
    fixed = HindsightSampling(config, ratio=0.25, share="fixed")
    batch = replay.sample(400, np.random.default_rng(0), fixed, rows)
    assert (batch.instruction.numpy() == HINDSIGHT).all(axis=1).sum() == 100  # 50 copies of each of 2
    assert HindsightSampling(config, ratio=0.25, share="capped").slots(400, len(rows)) == 2


def test_self_imitation_marks_the_achieving_episodes_and_every_relabelled_copy():
    replay = EpisodeReplay(100, 4, 3)
    failed, succeeded = episode(0), episode(1)
    succeeded.success[7:] = True  # achieves its own instruction from step 7
    replay.add(failed)
    replay.add(succeeded)
    replay.add(episode(2, signal=4))  # touched another object: a hindsight source
    sources = replay.hindsight_sources(use_expert=True, use_predictions=False)
    config = RelabelConfig(Strategy.FINAL, k=50)  # the whole approach, steps 0-4
    rows = replay.relabel_rows(sources, config, seed=0)
    assert sorted(rows.steps.tolist()) == [0, 1, 2, 3, 4]
    sampling = HindsightSampling(config, ratio=0.25, share="fixed")
    batch = replay.sample(400, np.random.default_rng(3), sampling, rows, clone_achieving=True)
    cloned = batch.cloned.numpy()
    relabelled = (batch.instruction.numpy() == HINDSIGHT).all(axis=1)
    source_episode = batch.state.numpy()[:, 0]
    assert relabelled.sum() == 100 and (cloned[relabelled] == 1).all()
    original = ~relabelled
    # every step of the successful episode, also those before its success, and nothing of the others
    np.testing.assert_array_equal(cloned[original], (source_episode[original] == 1).astype(np.float32))
    assert {0.0, 1.0} == set(cloned[original].tolist())
    assert replay.sample(64, np.random.default_rng(3), sampling, rows).cloned is None


def test_an_episode_added_after_a_sample_is_judged_on_its_own_success():
    replay = EpisodeReplay(100, 4, 3)
    replay.add(episode(0))
    first = replay.sample(200, np.random.default_rng(0), clone_achieving=True)
    assert (first.cloned.numpy() == 0).all()
    later = episode(1)
    later.success[3:] = True
    replay.add(later)
    batch = replay.sample(400, np.random.default_rng(1), clone_achieving=True)
    np.testing.assert_array_equal(batch.cloned.numpy(), (batch.state.numpy()[:, 0] == 1).astype(np.float32))
