"""Shared fixtures: real environments in PyBullet DIRECT mode."""

from __future__ import annotations

import os

import pytest

os.environ.setdefault("OMP_NUM_THREADS", "1")

from lanro.env import LanroEnv, Mode  # importing lanro.env registers the ids

MODES = [m.value for m in Mode]


@pytest.fixture(scope="session")
def hf_offline(tmp_path_factory) -> None:
    """LeRobot and Hugging Face libraries run offline with a throw-away cache."""
    os.environ["HF_HUB_OFFLINE"] = "1"
    os.environ["HF_HOME"] = str(tmp_path_factory.mktemp("hf-home"))


@pytest.fixture
def make_env():
    """Factory for LanroEnv instances that are closed after the test."""
    envs: list[LanroEnv] = []

    def factory(**kwargs) -> LanroEnv:
        env = LanroEnv(**kwargs)
        envs.append(env)
        return env

    yield factory
    for env in envs:
        env.close()
