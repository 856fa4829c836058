"""Small real datasets collected once per test session."""

from __future__ import annotations

from pathlib import Path

import pytest

from lanro.collect.collector import collect
from lanro.collect.config import CollectConfig

SMALL = CollectConfig(mode="colorshape", episodes=12, policy="mixed", seed=3, hindsight_prob=1.0)


@pytest.fixture(scope="session")
def small_dataset(tmp_path_factory) -> Path:
    """A 12-episode ColorShape dataset with every expert signal recorded."""
    out = tmp_path_factory.mktemp("data") / "cs-small"
    collect(SMALL, out)
    return out
