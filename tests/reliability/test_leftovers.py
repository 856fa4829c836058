"""What killed or failed commands leave behind never blocks the next run: temporary directories are
cleaned by the next writer, a directory caught half-way through a replacement is restored, an
interrupted run or collection that saved nothing starts over, and a damaged shard is rolled out again."""

from __future__ import annotations

import json
import os
import shutil

import numpy as np
import pytest

from lanro.atomic import temporary_sibling
from lanro.collect.cli import main as collect_cli
from lanro.collect.collector import collect, partial_dir, prepare, run_shards, shard_plan
from lanro.collect.config import CollectConfig
from lanro.datasets.errors import DatasetError
from lanro.datasets.reader import LanroDataset
from lanro.relabel.cli import main as relabel
from lanro.runtime.run_dir import RunDirectory
from lanro.runtime.shards import checksum_path, shard_path
from lanro.train.cli import main as train
from tests.reliability.checks import hidden_leftovers, refused

CONFIG = CollectConfig(mode="default", episodes=12, policy="mixed", seed=31, hindsight_prob=1.0)
OFFLINE = ["--offline", "--steps", "2", "--eval-every", "1", "--eval-episodes", "1", "--batch-size", "16"]


def test_killed_writers_temporary_directories_are_removed(work):
    out = work / "heir"
    for _ in range(2):  # what two killed relabels left
        stale = temporary_sibling(out)
        (stale / "data").mkdir(parents=True)
    assert relabel(["--with", "heir", "--in", str(work / "def-small"), "--out", str(out)]) == 0
    assert hidden_leftovers(work) == []


def test_a_replacement_killed_half_way_is_restored(work):
    original = LanroDataset(work / "def-other").fingerprint
    aside = temporary_sibling(work / "def-other", "replaced")
    os.replace(work / "def-other", aside)  # killed between moving the old one aside and the new one in
    assert relabel(["--with", "heir", "--in", str(work / "def-small"), "--out", str(work / "x")]) == 0
    assert collect_cli(["--episodes", "2", "--out", str(work / "def-other"), "--overwrite"]) == 0
    assert LanroDataset(work / "def-other").fingerprint != original  # restored, then replaced as asked
    assert hidden_leftovers(work) == []


def test_restored_dataset_is_not_silently_replaced(work, capsys):
    original = LanroDataset(work / "def-other").fingerprint
    os.replace(work / "def-other", temporary_sibling(work / "def-other", "replaced"))
    refused(capsys, collect_cli, ["--episodes", "2", "--out", work / "def-other"], 1, "already exists")
    assert LanroDataset(work / "def-other").fingerprint == original


def test_a_run_killed_before_its_first_checkpoint_can_be_resumed_or_rerun(work, capsys):
    out = work / "killed-run"
    argv = [*OFFLINE, "--dataset", str(work / "def-small"), "--out", str(out)]
    config = {"trainer": "offline", "datasets": [str(work / "def-small")]}
    RunDirectory.create(out, config)  # what a kill -9 before the first checkpoint leaves
    refused(capsys, train, argv, 1, "--resume")
    shutil.rmtree(out)
    assert train(argv) == 0
    shutil.rmtree(out / "checkpoints")
    (out / "metrics.jsonl").write_text("")
    assert train(["--resume", str(out)]) == 0
    assert "starting it from the beginning" in capsys.readouterr().out
    assert [row["updates"] for row in RunDirectory(out).metrics()] == [1, 2]


def test_a_failed_run_leaves_no_directory(work, capsys, monkeypatch):
    from lanro.train import offline

    def disk_full(*args, **kwargs):
        raise OSError(28, "No space left on device", str(work / "run2" / "checkpoints"))

    monkeypatch.setattr(offline, "save_agent", disk_full)
    argv = [*OFFLINE, "--dataset", work / "def-small", "--out", work / "run2"]
    refused(capsys, train, argv, 1, "No space left on device")
    assert not (work / "run2").exists() and hidden_leftovers(work) == []
    monkeypatch.undo()
    assert train([str(a) for a in argv]) == 0


def test_a_collection_that_saved_no_shard_starts_over(work):
    out = work / "ds"
    (partial_dir(out) / "shards").mkdir(parents=True)
    (partial_dir(out) / "collect.json").write_text("{damaged")
    summary = collect(CONFIG, out)
    assert summary.episodes == 12 and not partial_dir(out).exists()


def saved_first_shard(out):
    """An interrupted collection of CONFIG into ``out`` that saved its first shard only."""
    work, shard_size = prepare(out, CONFIG, resume=False, overwrite=False)
    first = shard_plan(CONFIG.episodes, shard_size)[0]
    run_shards(CONFIG, work / "shards", [first], 1, lambda ok, sig: None, lambda index: None)
    return shard_path(work / "shards", 0)


def test_a_shard_edited_after_saving_is_rolled_out_again(work):
    reference = collect(CONFIG, work / "reference")
    shard = saved_first_shard(work / "ds")
    with np.load(shard) as saved:
        arrays = dict(saved)
    arrays["actions"] = arrays["actions"] * 0.5
    with open(shard, "wb") as handle:
        np.savez(handle, **arrays)
    summary = collect(CONFIG, work / "ds", resume=True)
    assert summary.damaged_shards == 1
    assert summary.fingerprint == reference.fingerprint


def test_a_shard_of_other_episodes_is_refused(work):
    shard = saved_first_shard(work / "ds")
    with np.load(shard) as saved:
        arrays = dict(saved)
    arrays["seeds"] = arrays["seeds"] + 1
    with open(shard, "wb") as handle:
        np.savez(handle, **arrays)
    from lanro.runtime.shards import _sha256

    checksum_path(shard).write_text(_sha256(shard))  # checksum forged as well
    with pytest.raises(DatasetError, match="holds other episodes"):
        collect(CONFIG, work / "ds", resume=True)
    assert not (work / "ds").exists()


def test_damaged_collection_state_is_one_line(work, capsys):
    shard = saved_first_shard(work / "ds")
    assert shard.is_file()
    (partial_dir(work / "ds") / "collect.json").write_text(json.dumps({"config": 3}))
    argv = [
        "--episodes",
        "12",
        "--policy",
        "mixed",
        "--seed",
        "31",
        "--hindsight",
        "--resume",
        "--out",
        work / "ds",
    ]
    refused(capsys, collect_cli, argv, 1, "collect.json is damaged")
