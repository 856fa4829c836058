"""Observation version 2: the end-effector roll is continuous where the arm works, every dataset and
checkpoint records the version its numbers have, and data or models of the first release (the roll
on the +-pi wrap-around) are refused, with the fix, wherever they would meet the live environment or
data of the other version. They stay readable (``lanro-data info``)."""

from __future__ import annotations

import json
import shutil
from pathlib import Path

import numpy as np
import pytest

from lanro.agent.checkpoint import AgentCheckpointError, load_agent, save_agent
from lanro.agent.lcsac import LcsacAgent, SacConfig, Sizes
from lanro.datasets import schema as s
from lanro.datasets.cli import main as data_main
from lanro.datasets.errors import DatasetError
from lanro.datasets.merge import merge
from lanro.datasets.reader import LanroDataset
from lanro.env.core import LanroEnv
from lanro.env.language import Language
from lanro.env.layout import OBSERVATION_VERSION
from lanro.env.modes import Mode
from lanro.env.policies import ExpertPolicy
from lanro.file_hashes import SEAL_KEY, sealed
from lanro.hipss.checkpoint import CheckpointError, HipssCheckpoint
from lanro.hipss.model import HipssArchitecture, HipssModel
from lanro.train.cli import main as train_main
from tests.tamper import reseal

ROLL = 6  # the end effector's roll in the observation (docs/environment.md)


def test_the_roll_of_the_downward_gripper_never_jumps():
    env = LanroEnv(mode="default")
    try:
        for seed in range(3):
            obs, _ = env.reset(seed=seed)
            policy = ExpertPolicy(env.layout, env.language)
            policy.reset(obs, seed)
            rolls = [obs["observation"][ROLL]]
            for _ in range(50):
                obs, _, terminated, truncated, _ = env.step(policy.act(obs))
                rolls.append(obs["observation"][ROLL])
                if terminated or truncated:
                    break
            rolls = np.array(rolls)
            assert np.all((rolls >= 0) & (rolls < 2 * np.pi))
            assert np.abs(np.diff(rolls)).max() < 0.5  # the old (-pi, pi] roll jumped by ~2 pi
            assert np.abs(rolls - np.pi).max() < 0.5
    finally:
        env.close()


def first_release(dataset: Path, out: Path) -> Path:
    """A copy of ``dataset`` as the first release wrote it: no observation version in its content."""
    shutil.copytree(dataset, out)
    meta_path = out / s.LANRO_META_PATH
    meta = json.loads(meta_path.read_text())
    meta["content"].pop("observation_version")
    meta_path.write_text(json.dumps(meta))
    reseal(out)
    meta = json.loads(meta_path.read_text())
    meta["fingerprint"] = LanroDataset(out).recompute_fingerprint()  # of the content as it is now
    meta_path.write_text(json.dumps(meta))
    reseal(out)
    return out


def test_datasets_record_their_version_and_old_ones_read_as_version_1(small_dataset, tmp_path):
    assert LanroDataset(small_dataset).environment.observation_version == OBSERVATION_VERSION == 2
    old = LanroDataset(first_release(small_dataset, tmp_path / "old"))
    old.verify_files()
    assert old.recompute_fingerprint() == old.fingerprint
    assert old.environment.observation_version == 1
    assert data_main(["info", str(old.path)]) == 0


def test_an_old_dataset_is_refused_for_training_and_merging_with_the_fix(small_dataset, tmp_path, capsys):
    old = first_release(small_dataset, tmp_path / "old")
    code = train_main(["--offline", "--dataset", str(old), "--steps", "2", "--out", str(tmp_path / "run")])
    assert code == 1
    message = capsys.readouterr().err.strip().splitlines()[-1]
    assert "observation version 1" in message and "collect it again" in message
    assert not (tmp_path / "run").exists()
    with pytest.raises(DatasetError, match=r"observation_version differs \(2 vs 1\).*collect it again"):
        merge([LanroDataset(small_dataset), LanroDataset(old)], tmp_path / "merged")
    assert not (tmp_path / "merged").exists()


def test_a_policy_of_the_first_release_is_refused_with_the_fix(tmp_path):
    agent = LcsacAgent(Sizes(observation=46, action=3, vocabulary=9), SacConfig())
    save_agent(agent, tmp_path / "agent", {"vocabulary": []})
    load_agent(tmp_path / "agent")  # this release's loads
    config = tmp_path / "agent" / "agent.json"
    meta = json.loads(config.read_text())
    meta.pop(SEAL_KEY)
    meta.pop("observation_version")
    config.write_text(json.dumps(sealed(meta)))
    with pytest.raises(AgentCheckpointError, match=r"observation version 1.*train the policy again"):
        load_agent(tmp_path / "agent")


def test_a_hipss_model_fits_only_data_of_its_version():
    language = Language(Mode.DEFAULT)
    model = HipssModel(HipssArchitecture(observation_size=46, vocabulary_size=language.size, hidden=8))
    vocabulary = list(language.vocabulary)
    current = HipssCheckpoint(model=model, language=language, meta={"observation_version": 2})
    current.check_fits(vocabulary, 46, "the dataset", 2)
    with pytest.raises(
        CheckpointError, match="trained on observation version 2 but the dataset has version 1"
    ):
        current.check_fits(vocabulary, 46, "the dataset", 1)
    old = HipssCheckpoint(model=model, language=language, meta={})  # the first release recorded none
    with pytest.raises(CheckpointError, match="version 1 but the dataset has version 2"):
        old.check_fits(vocabulary, 46, "the dataset", 2)
