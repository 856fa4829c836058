"""`lanro-train --offline --bc-on achieving`: behaviour cloning imitates only the transitions of episodes
that achieve their instruction (the successful episodes and every relabelled transition), on real data."""

import json

import numpy as np
import torch
import torch.nn.functional as F

from lanro.agent.lcsac import cloning_loss
from lanro.datasets.reader import LanroDataset
from lanro.relabel.cli import main as relabel
from lanro.train.cli import main as train
from lanro.train.config import OfflineConfig
from lanro.train.dataset_source import DatasetSource

OFFLINE = ["--steps", "40", "--eval-every", "40", "--eval-episodes", "2", "--batch-size", "128"]


def heir_dataset(source, tmp_path):
    """The source dataset with HEIR's relabelled transitions appended."""
    out = tmp_path / "heir"
    assert relabel(["--with", "heir", "--in", str(source), "--out", str(out), "--k", "4"]) == 0
    return out


def test_the_cloned_transitions_are_those_of_episodes_that_achieve_their_instruction(noisy_default, tmp_path):
    dataset = LanroDataset(heir_dataset(noisy_default, tmp_path))
    source = DatasetSource([dataset])
    part = dataset.transitions()
    expected = np.zeros(len(source), dtype=bool)
    for episode in np.unique(part["episode"]):  # one episode at a time, as a reader would check it
        rows = np.flatnonzero(part["episode"] == episode)
        relabelled = bool(part["method"][rows[0]] != 0)
        expected[rows] = relabelled or bool(part["success"][rows].any())
    assert np.array_equal(source.achieving.astype(bool), expected)
    original = source.achieving[source.original]
    assert 0 < original.mean() < 1  # the noisy expert succeeds in some episodes and fails in others
    assert source.achieving[source.relabelled].all() and len(source.relabelled) > 0
    rng = np.random.default_rng(0)
    batch = source.sample(256, rng, clone_achieving=True)
    assert batch.cloned is not None and set(batch.cloned.tolist()) <= {0.0, 1.0}
    assert source.sample(256, rng).cloned is None


def test_the_cloning_loss_counts_only_the_cloned_transitions():
    policy = torch.tensor([[0.0, 0.0], [1.0, 1.0], [0.5, -0.5]])
    data = torch.tensor([[0.2, 0.0], [-1.0, -1.0], [0.5, 0.5]])
    assert torch.isclose(cloning_loss(policy, data, None), F.mse_loss(policy, data))
    picked = cloning_loss(policy, data, torch.tensor([1.0, 0.0, 1.0]))
    assert torch.isclose(picked, F.mse_loss(policy[[0, 2]], data[[0, 2]]))
    assert cloning_loss(policy, data, torch.zeros(3)) == 0.0  # a batch with nothing to imitate


def test_bc_on_achieving_is_recorded_resumed_and_changes_what_is_imitated(noisy_default, tmp_path, capsys):
    heir = heir_dataset(noisy_default, tmp_path)
    runs = {}
    for bc_on in ("all", "achieving"):
        out = tmp_path / f"run-{bc_on}"
        command = ["--offline", "--dataset", str(heir), *OFFLINE, "--relabel-ratio", "0.25"]
        assert train([*command, "--bc-on", bc_on, "--out", str(out)]) == 0
        runs[bc_on] = [json.loads(line) for line in (out / "metrics.jsonl").read_text().splitlines()]
        assert json.loads((out / "config.json").read_text())["bc_on"] == bc_on
    assert runs["all"][-1]["bc_loss"] != runs["achieving"][-1]["bc_loss"]
    # a run written before the option existed imitated every transition
    old = json.loads((tmp_path / "run-all" / "config.json").read_text())
    old.pop("bc_on")
    assert OfflineConfig.from_dict(old).bc_on == "all"
    assert train(["--online", "--bc-on", "achieving", "--out", str(tmp_path / "online")]) == 2
    assert "--bc-on" in capsys.readouterr().err


def test_online_self_imitation_runs_end_to_end_and_is_recorded(tmp_path):
    out = tmp_path / "online"
    command = ["--online", "--hindsight", "heir", "--strategy", "final", "--k", "50", "--workers", "0"]
    command += ["--epochs", "1", "--cycles", "2", "--episodes-per-worker", "2", "--updates-per-cycle", "2"]
    command += ["--batch-size", "64", "--eval-episodes", "1", "--replay-size", "5000"]
    assert train([*command, "--bc-on", "achieving", "--bc-weight", "10", "--out", str(out)]) == 0
    config = json.loads((out / "config.json").read_text())
    assert config["bc_on"] == "achieving" and config["sac"]["bc_weight"] == 10.0
    row = json.loads((out / "metrics.jsonl").read_text().splitlines()[-1])
    assert row["bc_loss"] >= 0.0
