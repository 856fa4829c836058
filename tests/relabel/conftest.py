"""Real datasets collected once per test session for the relabelling tests."""

from __future__ import annotations

from pathlib import Path

import pytest

from lanro.collect.collector import collect
from lanro.collect.config import CollectConfig

# Noisy expert with every expert signal recorded: successes for HIPSS, wrong-object contacts for both.
NOISY_DEFAULT = CollectConfig(
    mode="default", episodes=240, policy="noisy-expert", seed=11, hindsight_prob=1.0
)
MIXED_COLORSHAPE = CollectConfig(mode="colorshape", episodes=16, policy="mixed", seed=5, hindsight_prob=1.0)


@pytest.fixture(scope="session")
def noisy_default(tmp_path_factory) -> Path:
    """240 Default episodes of the noisy expert."""
    out = tmp_path_factory.mktemp("relabel-data") / "def-noisy"
    collect(NOISY_DEFAULT, out, workers=2)
    return out


@pytest.fixture(scope="session")
def mixed_colorshape(tmp_path_factory) -> Path:
    """16 ColorShape episodes of the mixed policy (many wrong-object contacts)."""
    out = tmp_path_factory.mktemp("relabel-data") / "cs-mixed"
    collect(MIXED_COLORSHAPE, out)
    return out
