"""lanro-data: list with lineage, info, validate, merge (and its refusals), Minari export."""

import json
import os
import shutil

import numpy as np
import pytest

from lanro.collect.collector import collect
from lanro.collect.config import CollectConfig
from lanro.datasets.cli import main
from lanro.datasets.reader import LanroDataset


@pytest.fixture(scope="module")
def root(tmp_path_factory, small_dataset):
    root = tmp_path_factory.mktemp("root")
    shutil.copytree(small_dataset, root / "cs-small")
    collect(
        CollectConfig(mode="colorshape", episodes=4, policy="expert", seed=9, hindsight_prob=1.0),
        root / "cs-more",
    )
    collect(CollectConfig(mode="default", episodes=3, policy="expert", seed=9), root / "def")
    return root


def test_merge_list_and_info(root, capsys):
    assert main(["--root", str(root), "merge", "cs-small", "cs-more", "--out", str(root / "cs-all")]) == 0
    merged = LanroDataset(root / "cs-all")
    small, more = LanroDataset(root / "cs-small"), LanroDataset(root / "cs-more")
    assert merged.num_episodes == 16 and merged.num_frames == 800
    np.testing.assert_array_equal(merged.episode(12).states, more.episode(0).states)
    assert merged.episode(3).instruction == small.episode(3).instruction
    assert [p["fingerprint"] for p in merged.content["parents"]] == [small.fingerprint, more.fingerprint]
    assert merged.recompute_fingerprint() == merged.fingerprint
    capsys.readouterr()
    assert main(["--root", str(root), "list"]) == 0
    listing = capsys.readouterr().out
    assert "merge of cs-small, cs-more" in listing and "collected (expert, seed 9)" in listing
    os.environ["LANRO_DATA_ROOT"] = str(root)
    try:
        assert main(["info", "cs-all", "--json"]) == 0  # by name, root from the environment
    finally:
        del os.environ["LANRO_DATA_ROOT"]
    info = json.loads(capsys.readouterr().out)
    assert info["episodes"] == 16 and sum(info["instructions"].values()) == 16
    assert main(["--root", str(root), "info", "cs-all"]) == 0
    assert "instructions (" in capsys.readouterr().out


def test_merge_refuses_incompatible_datasets_and_leaves_nothing(root, capsys):
    assert main(["--root", str(root), "merge", "cs-small", "def", "--out", str(root / "bad")]) == 1
    error = capsys.readouterr().err
    assert "cannot merge" in error and "differ" in error
    assert not (root / "bad").exists()
    assert main(["--root", str(root), "merge", "cs-small", "cs-small", "--out", str(root / "bad")]) == 1
    assert "given twice" in capsys.readouterr().err


def test_unknown_dataset_name(root, capsys):
    assert main(["--root", str(root), "info", "nope"]) == 1
    assert "no dataset 'nope'" in capsys.readouterr().err


def test_validate_checks_fingerprint_and_lerobot(root, capsys, hf_offline):
    assert main(["--root", str(root), "validate", "cs-more"]) == 0
    out = capsys.readouterr().out
    assert "fingerprint" in out and "LeRobotDataset loads it" in out
    damaged = root / "damaged"
    shutil.copytree(root / "cs-more", damaged)
    import pyarrow.compute as pc
    import pyarrow.parquet as pq

    data = next(damaged.glob("data/*/*.parquet"))
    table = pq.read_table(data)
    index = table.schema.get_field_index("action")
    flipped = pc.list_flatten(table.column("action")).to_numpy() * -1
    import pyarrow as pa

    table = table.set_column(index, "action", pa.FixedSizeListArray.from_arrays(pa.array(flipped), 3))
    pq.write_table(table, data)
    assert main(["--root", str(root), "validate", "damaged", "--no-lerobot"]) == 1
    assert "was modified or damaged" in capsys.readouterr().err
    shutil.rmtree(damaged)


def test_minari_export_loads_in_minari(root, tmp_path, monkeypatch):
    target = tmp_path / "minari"
    assert main(["--root", str(root), "export", "cs-more", "--format", "minari", "--out", str(target)]) == 0
    monkeypatch.setenv("MINARI_DATASETS_PATH", str(target))
    import minari

    dataset = minari.load_dataset("lanro/cs-more-v0")
    ours = LanroDataset(root / "cs-more")
    assert dataset.total_episodes == 4 and dataset.total_steps == 200
    episode = dataset[1]
    record = ours.episode(1)
    np.testing.assert_array_equal(episode.observations["observation"][:-1], record.states)
    np.testing.assert_array_equal(episode.observations["observation"][-1], record.next_states[-1])
    np.testing.assert_array_equal(episode.actions, record.actions)
    assert episode.observations["instruction"].dtype == np.int64
    assert dataset.observation_space["instruction"].nvec.tolist() == [17] * 4
    assert "lanro/cs-more-v0" in minari.list_local_datasets()
    assert main(["--root", str(root), "export", "cs-more", "--out", str(target)]) == 1  # never overwritten


def test_camera_frames_are_lerobot_images(tmp_path, hf_offline):
    config = CollectConfig(
        mode="default", episodes=2, policy="expert", camera="front", camera_height=32, camera_width=40
    )
    collect(config, tmp_path / "cam")
    ours = LanroDataset(tmp_path / "cam")
    assert ours.features["observation.images.front"]["dtype"] == "image"
    record = ours.episode(1, images=True)
    assert record.images["front"].shape == (50, 32, 40, 3) and record.images["front"].std() > 5
    from lanro.datasets.lerobot_compat import load_lerobot

    item = load_lerobot(tmp_path / "cam")[60]
    assert tuple(item["observation.images.front"].shape) == (3, 32, 40)


def test_list_and_info_report_the_same_success_rate_for_a_relabelled_dataset(root, capsys):
    from lanro.hindsight.relabelling import RelabelConfig
    from lanro.relabel.pipeline import relabel_dataset

    relabel_dataset(LanroDataset(root / "cs-small"), root / "cs-heir", "heir", RelabelConfig())
    relabelled = LanroDataset(root / "cs-heir")
    assert relabelled.num_episodes > LanroDataset(root / "cs-small").num_episodes  # relabelled ones added
    capsys.readouterr()
    assert main(["--root", str(root), "info", "cs-heir", "--json"]) == 0
    info = json.loads(capsys.readouterr().out)
    assert main(["--root", str(root), "list"]) == 0
    row = next(line for line in capsys.readouterr().out.splitlines() if line.startswith("cs-heir "))
    assert f"{info['success_rate']:.1%}" in row.split()
    assert info["success_rate"] == LanroDataset(root / "cs-small").rates()["success"]  # copies left out
    shutil.rmtree(root / "cs-heir")


def test_validate_prints_no_third_party_warning(root, hf_offline):
    import subprocess
    import sys
    from pathlib import Path

    script = Path(sys.executable).parent / "lanro-data"
    done = subprocess.run(
        [str(script), "--root", str(root), "validate", "cs-more"], capture_output=True, text=True, timeout=300
    )
    assert done.returncode == 0 and "LeRobotDataset loads it" in done.stdout
    assert done.stderr == ""  # no banner, no torchcodec warning
