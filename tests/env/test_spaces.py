"""Spaces, registration, argument checking, rendering and closing of the environment."""

import warnings

import gymnasium as gym
import numpy as np
import pybullet as pb
import pytest
from gymnasium.utils.env_checker import check_env

from lanro.env import ENV_IDS, LanroEnv
from lanro.env.registration import GENERIC_ID

OBSERVATION_SIZES = {"default": 46, "color": 58, "shape": 52, "colorshape": 64}


@pytest.mark.parametrize("mode", list(OBSERVATION_SIZES))
def test_observation_sizes_and_dtypes(make_env, mode):
    env = make_env(mode=mode)
    obs, info = env.reset(seed=0)
    assert env.observation_space["observation"].shape == (OBSERVATION_SIZES[mode],)
    assert obs["observation"].dtype == np.float32 and obs["observation"].shape == (OBSERVATION_SIZES[mode],)
    assert obs["instruction"].dtype == np.int64 and obs["instruction"].shape == (4,)
    assert env.observation_space.contains(obs)
    assert env.language.decode(obs["instruction"]) == info["instruction"]


def test_action_space_is_3d_displacement(make_env):
    env = make_env()
    assert env.action_space == gym.spaces.Box(-1.0, 1.0, shape=(3,), dtype=np.float32)


def test_instruction_bound_is_the_vocabulary(make_env):
    env = make_env(mode="colorshape")
    assert env.observation_space["instruction"].nvec.tolist() == [17] * 4


@pytest.mark.parametrize("env_id", [*ENV_IDS, GENERIC_ID])
def test_gymnasium_env_checker_passes_for_every_id(env_id):
    env = gym.make(env_id, render_mode="rgb_array", render_width=64, render_height=48)
    with warnings.catch_warnings():
        warnings.simplefilter("error")
        check_env(env.unwrapped, skip_render_check=False)
    env.close()


def test_paper_ids_set_mode_and_hindsight_and_accept_overrides():
    env = gym.make("PandaNLReach2ShapeHI-v0", num_objects=3, synonyms=True, terminate_on_success=True)
    inner = env.unwrapped
    assert inner.mode.value == "shape" and inner.hindsight_prob == 0.25 and inner.num_objects == 3
    assert inner.language.synonyms and inner.terminate_on_success
    assert inner.observation_space["observation"].shape == (16 + 3 * 18,)
    env.close()
    plain = gym.make("PandaNLReach2Color-v0").unwrapped
    assert plain.hindsight_prob == 0.0 and plain.mode.value == "color"
    plain.close()


@pytest.mark.parametrize(
    ("kwargs", "message"),
    [
        ({"mode": "colour"}, "default, color, shape, colorshape"),
        ({"num_objects": 0}, "num_objects=0 is not valid: choose one of 1, 2, 3, 4"),
        ({"hindsight_prob": 1.5}, r"probability in \[0, 1\]"),
        ({"render_mode": "human"}, "None, 'rgb_array'"),
        ({"max_episode_steps": 0}, "positive integer"),
        ({"synonyms": "yes"}, "False, True"),
    ],
)
def test_bad_arguments_raise_value_errors_listing_valid_values(kwargs, message):
    with pytest.raises(ValueError, match=message):
        LanroEnv(**kwargs)


def test_bad_actions_are_rejected(make_env):
    env = make_env()
    env.reset(seed=0)
    with pytest.raises(ValueError, match="3 finite numbers"):
        env.step(np.array([0.0, np.nan, 0.0]))
    with pytest.raises(ValueError, match="3 finite numbers"):
        env.step(np.zeros(4))


def test_step_before_reset_is_an_error(make_env):
    with pytest.raises(RuntimeError, match="reset"):
        make_env().step(np.zeros(3))


def test_rgb_array_rendering_is_headless_and_shows_the_scene(make_env):
    env = make_env(render_mode="rgb_array", render_width=96, render_height=64)
    env.reset(seed=3)
    frame = env.render()
    assert frame.shape == (64, 96, 3) and frame.dtype == np.uint8
    assert frame.std() > 10  # not a blank image


def test_close_frees_the_physics_client():
    env = LanroEnv()
    client = env.sim.client
    assert pb.getConnectionInfo(client)["isConnected"] == 1
    env.close()
    assert pb.getConnectionInfo(client)["isConnected"] == 0
    env.close()  # idempotent


def test_episodes_truncate_at_50_steps_and_success_does_not_terminate(make_env):
    env = make_env()
    env.reset(seed=0)
    for step in range(1, 51):
        _, _, terminated, truncated, info = env.step(np.zeros(3, dtype=np.float32))
        assert not terminated
        assert truncated == (step == 50)
        assert "is_success" in info
