"""Same reset(seed) and same actions give bit-identical observations, whatever ran before, in any process."""

import hashlib
import subprocess
import sys

import numpy as np
import pytest

from lanro.env import LanroEnv
from lanro.env.policies import make_policy

ACTIONS = np.random.default_rng(123).uniform(-1, 1, size=(50, 3)).astype(np.float32)


def trajectory_digest(env: LanroEnv, seed: int) -> str:
    """SHA-256 of every observation, reward and success flag of one episode with the fixed actions."""
    digest = hashlib.sha256()
    obs, _ = env.reset(seed=seed)
    digest.update(obs["observation"].tobytes() + obs["instruction"].tobytes())
    for action in ACTIONS:
        obs, reward, _, _, info = env.step(action)
        digest.update(obs["observation"].tobytes() + np.float64(reward).tobytes())
        digest.update(bytes([info["is_success"]]))
    return digest.hexdigest()


def disturb(env: LanroEnv) -> None:
    """Run unrelated episodes (a pushy expert and random actions) so contact caches and generators differ."""
    policy = make_policy("noisy-expert", env.layout, env.language, seed=7)
    for seed in (11, 12):
        obs, _ = env.reset(seed=seed)
        policy.reset(obs, seed=seed)
        for _ in range(50):
            obs, *_ = env.step(policy.act(obs))
    env.reset()
    for _ in range(17):
        env.step(env.action_space.sample())


@pytest.mark.parametrize("mode", ["default", "colorshape"])
def test_two_fresh_instances_agree(make_env, mode):
    assert trajectory_digest(make_env(mode=mode), 5) == trajectory_digest(make_env(mode=mode), 5)


@pytest.mark.parametrize("mode", ["shape", "colorshape"])
def test_history_does_not_change_a_seeded_episode(make_env, mode):
    fresh = trajectory_digest(make_env(mode=mode), 9)
    used = make_env(mode=mode, hindsight_prob=0.25)
    disturb(used)
    assert trajectory_digest(used, 9) == fresh
    other = make_env(mode="color")  # another client in the same process
    disturb(other)
    assert trajectory_digest(used, 9) == fresh


def test_unseeded_reset_continues_the_generator(make_env):
    a, b = make_env(mode="colorshape"), make_env(mode="colorshape")
    a.reset(seed=3)
    b.reset(seed=3)
    for _ in range(3):
        np.testing.assert_array_equal(a.reset()[0]["observation"], b.reset()[0]["observation"])
    assert not np.array_equal(a.reset(seed=3)[0]["observation"], a.reset()[0]["observation"])


def test_a_fresh_process_gives_the_same_bits(make_env):
    code = (
        "from tests.env.test_determinism import trajectory_digest;"
        "from lanro.env import LanroEnv;"
        "print(trajectory_digest(LanroEnv(mode='colorshape'), 21))"
    )
    out = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, check=True)
    used = make_env(mode="colorshape")
    disturb(used)
    assert out.stdout.strip().splitlines()[-1] == trajectory_digest(used, 21)


def test_noisy_policies_are_reproducible_from_their_seed(make_env):
    env = make_env(mode="color")

    def actions(seed):
        policy = make_policy("noisy-expert", env.layout, env.language, epsilon=0.3, seed=0)
        obs, _ = env.reset(seed=seed)
        policy.reset(obs, seed=seed)
        out = []
        for _ in range(20):
            action = policy.act(obs)
            out.append(action)
            obs, *_ = env.step(action)
        return np.array(out)

    np.testing.assert_array_equal(actions(4), actions(4))
    assert not np.array_equal(actions(4), actions(5))
