"""Small real inputs for the reliability suite: datasets, a trained policy and a HIPSS model, made once
per session; every test works on copies."""

from __future__ import annotations

import os
import shutil
from pathlib import Path

import pytest

from lanro.collect.collector import collect
from lanro.collect.config import CollectConfig

SMALL = CollectConfig(mode="default", episodes=6, policy="mixed", seed=21, hindsight_prob=1.0)
OTHER = CollectConfig(mode="default", episodes=4, policy="expert", seed=22, hindsight_prob=1.0)
COLOR = CollectConfig(mode="color", episodes=3, policy="expert", seed=23)
EXPERT = CollectConfig(mode="default", episodes=14, policy="expert", seed=24)  # successes for HIPSS


@pytest.fixture(scope="session")
def inputs(tmp_path_factory) -> Path:
    """``def-small`` (6 Default episodes, expert signals), ``def-other`` (4 more, same mode),
    ``color`` (3 Color episodes), ``def-expert`` (14 expert episodes), a 2-update offline run ``run``
    and a HIPSS model ``hipss``."""
    from lanro.datasets.reader import LanroDataset
    from lanro.hipss.checkpoint import save_checkpoint
    from lanro.hipss.training import HipssTrainConfig, train_hipss
    from lanro.train.cli import main as train

    root = tmp_path_factory.mktemp("reliability")
    collect(SMALL, root / "def-small")
    collect(OTHER, root / "def-other")
    collect(COLOR, root / "color")
    os.environ["LANRO_NO_PROGRESS"] = "1"
    options = ["--steps", "2", "--eval-every", "1", "--eval-episodes", "1", "--batch-size", "16"]
    code = train(["--offline", "--dataset", str(root / "def-small"), *options, "--out", str(root / "run")])
    assert code == 0
    collect(EXPERT, root / "def-expert")
    dataset = LanroDataset(root / "def-expert")
    trained = train_hipss(dataset, HipssTrainConfig(epochs=1, patience=1, seed=0))
    save_checkpoint(
        trained.model,
        trained.language,
        root / "hipss",
        {"training": {"dataset_fingerprint": "0" * 16}, "validation": trained.validation},
    )
    return root


@pytest.fixture
def work(inputs, tmp_path) -> Path:
    """A private copy of the inputs (tests may damage it)."""
    target = tmp_path / "work"
    shutil.copytree(inputs, target)
    return target
