"""Success logic and the expert hindsight signal, with real physics and the scripted policies."""

import numpy as np
import pytest

from lanro.env.policies import ExpertPolicy, WrongObjectPolicy, goal_index
from lanro.env.reach import SUCCESS_DISPLACEMENT
from tests.conftest import MODES


def run_episode(env, policy, seed):
    """Roll out one episode; return the list of (obs, reward, terminated, truncated, info)."""
    obs, _ = env.reset(seed=seed)
    policy.reset(obs, seed=seed)
    steps = []
    while True:
        obs, reward, terminated, truncated, info = env.step(policy.act(obs))
        steps.append((obs, reward, terminated, truncated, info))
        if terminated or truncated:
            return steps


# Default and ColorShape in the default suite (the simplest and the richest vocabulary); Color and Shape,
# the same check on the other two vocabularies, with the slow tests (the default suite near its budget)
SLOW_MODES = ("color", "shape")


@pytest.mark.parametrize(
    "mode", [pytest.param(m, marks=pytest.mark.slow) if m in SLOW_MODES else m for m in MODES]
)
def test_expert_succeeds_at_the_final_step_in_90_percent_of_50_episodes(make_env, mode):
    env = make_env(mode=mode)
    policy = ExpertPolicy(env.layout, env.language)
    finals = [run_episode(env, policy, seed)[-1] for seed in range(50)]
    assert sum(info["is_success"] for *_, info in finals) >= 45
    assert all(reward == (0.0 if info["is_success"] else -1.0) for _, reward, _, _, info in finals)


def test_success_needs_a_finger_on_the_goal_object(make_env):
    env = make_env()
    env.reset(seed=1)
    for _ in range(50):
        _, reward, _, _, info = env.step(np.zeros(3, dtype=np.float32))
        assert not info["is_success"] and reward == -1.0


def test_pushing_the_goal_object_away_breaks_success(make_env):
    env = make_env()
    policy = ExpertPolicy(env.layout, env.language)
    obs, _ = env.reset(seed=2)
    policy.reset(obs)
    for _ in range(10):
        obs, _, _, _, info = env.step(policy.act(obs))
    assert info["is_success"]
    goal = goal_index(env.layout, env.language, obs)
    start = env.layout.object_position(obs["observation"], goal).copy()
    # Drop beside the object and drive the fingers through it horizontally.
    away = start[:2] - env.layout.ee_position(obs["observation"])[:2]
    away /= np.linalg.norm(away)
    for _ in range(25):
        target = np.r_[env.layout.object_position(obs["observation"], goal)[:2] + 0.05 * away, 0.02]
        obs, reward, _, _, info = env.step(np.clip((target - obs["observation"][:3]) / 0.04, -1, 1))
    moved = np.linalg.norm(env.layout.object_position(obs["observation"], goal) - start)
    assert env.task.displacement(env._positions) >= SUCCESS_DISPLACEMENT and moved > SUCCESS_DISPLACEMENT
    assert not info["is_success"] and reward == -1.0


@pytest.mark.parametrize("mode", MODES)
def test_touching_the_wrong_object_gives_the_expert_sentence_once(make_env, mode):
    env = make_env(mode=mode, hindsight_prob=1.0)
    policy = WrongObjectPolicy(env.layout, env.language)
    for seed in range(5):
        steps = run_episode(env, policy, seed)
        signals = [(t, info) for t, (*_, info) in enumerate(steps) if "hindsight_instruction" in info]
        assert len(signals) == 1, "exactly one expert signal per episode"
        t, info = signals[0]
        touched = env.task.episode.objects[policy.target]
        sentence = info["hindsight_instruction"]
        assert sentence in env.language.sentences(touched)
        assert sentence != env.instruction
        np.testing.assert_array_equal(info["hindsight_instruction_tokens"], env.language.encode(sentence))
        assert info["hindsight_instruction_tokens"].dtype == np.int64
        assert steps[t][4]["wrong_object_contact"]
        assert not any(s[4]["wrong_object_contact"] for s in steps[:t])
        assert not any(s[2] for s in steps), "the signal never ends the episode"
        assert len(steps) == 50


@pytest.mark.parametrize("env_id", ["PandaNLReach2-v0", "PandaNLReach2ColorShape-v0"])
def test_no_signal_in_ids_without_hindsight(env_id):
    import gymnasium as gym

    env = gym.make(env_id).unwrapped
    policy = WrongObjectPolicy(env.layout, env.language)
    for seed in range(3):
        steps = run_episode(env, policy, seed)
        assert any(info["wrong_object_contact"] for *_, info in steps)
        assert not any("hindsight_instruction" in info for *_, info in steps)
    env.close()


def test_hindsight_prob_gates_a_quarter_of_episodes(make_env):
    env = make_env(hindsight_prob=0.25)
    armed = []
    for seed in range(400):
        env.reset(seed=seed)
        armed.append(env.task.episode.hindsight_armed)
    assert 0.19 < np.mean(armed) < 0.31


def test_same_seed_gives_the_same_scene_with_and_without_hindsight(make_env):
    plain, hi = make_env(mode="colorshape"), make_env(mode="colorshape", hindsight_prob=0.25)
    for seed in range(5):
        a, _ = plain.reset(seed=seed)
        b, _ = hi.reset(seed=seed)
        np.testing.assert_array_equal(a["observation"], b["observation"])
        np.testing.assert_array_equal(a["instruction"], b["instruction"])


def test_objects_rest_on_the_table_apart_from_each_other(make_env):
    env = make_env(mode="colorshape", num_objects=3)
    for seed in range(30):
        obs, _ = env.reset(seed=seed)
        positions = np.array([env.layout.object_position(obs["observation"], i) for i in range(3)])
        assert np.all(np.abs(positions[:, :2]) <= 0.15)
        gaps = [np.linalg.norm(positions[i, :2] - positions[j, :2]) for i, j in ((0, 1), (0, 2), (1, 2))]
        assert min(gaps) > 0.12
        heights = [o.shape.half_height for o in env.task.episode.objects]
        np.testing.assert_allclose(positions[:, 2], heights, atol=1e-6)
        names = [o.name for o in env.task.episode.objects]
        assert len(set(names)) == 3
