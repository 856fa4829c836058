"""Compatibility with the real lerobot 0.4.4 package (installed by the test set-up, never mocked)."""

import numpy as np
import pytest
import torch

from lanro.datasets import schema as s
from lanro.datasets.lerobot_compat import import_lerobot_dataset, load_lerobot
from lanro.datasets.reader import LanroDataset


@pytest.fixture(scope="module")
def lerobot(hf_offline):
    module = import_lerobot_dataset()
    assert module is not None, "the test set-up installs lerobot 0.4.4 (see README)"
    return module


def test_lerobot_loads_counts_and_tasks(lerobot, small_dataset):
    ours = LanroDataset(small_dataset)
    theirs = load_lerobot(small_dataset)
    assert isinstance(theirs, lerobot.LeRobotDataset)
    assert len(theirs) == ours.num_frames and theirs.num_episodes == ours.num_episodes
    for index in (0, 137, 599):
        item = theirs[index]
        episode = int(item["episode_index"])
        assert item["task"] == ours.episode(episode).instruction
        np.testing.assert_array_equal(item[s.STATE].numpy(), ours.column(s.STATE)[index])
        np.testing.assert_array_equal(item[s.NEXT_STATE].numpy(), ours.column(s.NEXT_STATE)[index])
        np.testing.assert_array_equal(item[s.INSTRUCTION].numpy(), ours.column(s.INSTRUCTION)[index])


def test_lerobot_shuffled_dataloader_batch(lerobot, small_dataset):
    theirs = load_lerobot(small_dataset)
    generator = torch.Generator().manual_seed(0)
    loader = torch.utils.data.DataLoader(theirs, batch_size=16, shuffle=True, generator=generator)
    batch = next(iter(loader))
    assert batch[s.STATE].shape == (16, 64) and batch[s.STATE].dtype == torch.float32
    assert batch[s.ACTION].shape == (16, 3)
    assert batch[s.INSTRUCTION].dtype == torch.int64
    assert len(batch["task"]) == 16
    assert sorted(batch["index"].tolist()) != list(range(16)), "shuffled"


def test_merge_with_a_dataset_written_by_lerobot(lerobot, small_dataset, tmp_path):
    from lerobot.datasets.dataset_tools import merge_datasets

    ours = LanroDataset(small_dataset)
    user_features = {
        k: {**v, "shape": tuple(v["shape"])} for k, v in ours.features.items() if k not in s.DEFAULT_FEATURES
    }
    written = lerobot.LeRobotDataset.create(
        repo_id="local/lerobot-written",
        fps=s.FPS,
        root=tmp_path / "lerobot-written",
        features=user_features,
        robot_type=s.ROBOT_TYPE,
        use_videos=False,
    )
    for episode in (0, 1):
        start, stop = ours.episode_bounds[episode], ours.episode_bounds[episode + 1]
        for index in range(start, stop):
            frame = {}
            for name, feature in user_features.items():
                value = ours.column(name)[index]
                frame[name] = np.asarray(value, dtype=feature["dtype"]).reshape(feature["shape"])
            frame["task"] = "reach the written square"
            written.add_frame(frame)
        written.save_episode()
    written.finalize()

    merged = merge_datasets(
        [
            load_lerobot(small_dataset),
            lerobot.LeRobotDataset("local/lerobot-written", root=tmp_path / "lerobot-written"),
        ],
        output_repo_id="local/merged",
        output_dir=tmp_path / "merged",
    )
    assert merged.num_episodes == ours.num_episodes + 2
    assert len(merged) == ours.num_frames + 100
    assert merged[ours.num_frames]["task"] == "reach the written square"
    assert merged[0]["task"] == ours.episode(0).instruction
    np.testing.assert_array_equal(merged[ours.num_frames + 3][s.STATE].numpy(), ours.column(s.STATE)[3])
