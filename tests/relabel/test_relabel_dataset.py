"""`lanro-relabel --with heir` on real collected datasets: contents, provenance, determinism, errors."""

import json

import numpy as np
import pytest

from lanro.datasets import schema as s
from lanro.datasets.lerobot_compat import import_lerobot_dataset, load_lerobot
from lanro.datasets.reader import LanroDataset
from lanro.relabel.cli import main
from tests.cli import exit_code


def relabel(*args):
    return exit_code(main, ["--with", "heir", *args])


@pytest.fixture(scope="module")
def heir_dataset(mixed_colorshape, tmp_path_factory):
    out = tmp_path_factory.mktemp("heir") / "cs-heir"
    assert relabel("--in", mixed_colorshape, "--out", out, "--strategy", "future", "--k", 3) == 0
    return out


def test_output_holds_the_originals_then_one_relabelled_episode_per_signal(mixed_colorshape, heir_dataset):
    source, out = LanroDataset(mixed_colorshape), LanroDataset(heir_dataset)
    signals = np.flatnonzero(source.episodes["hindsight_step"] >= 0)
    assert len(signals) >= 4, "the mixed policy touches wrong objects often"
    assert out.num_episodes == source.num_episodes + len(signals)
    assert out.episodes["method"][: source.num_episodes].tolist() == ["original"] * source.num_episodes
    assert out.episodes["method"][source.num_episodes :].tolist() == ["heir"] * len(signals)
    for index in range(source.num_episodes):
        a, b = source.episode(index), out.episode(index)
        assert a.instruction == b.instruction and b.method == "original"
        np.testing.assert_array_equal(a.states, b.states)
        np.testing.assert_array_equal(a.rewards, b.rewards)
    for offset, index in enumerate(signals):
        original = source.episode(int(index))
        record = out.episode(source.num_episodes + offset)
        t = original.hindsight_step
        assert record.method == "heir" and record.source_episode == index
        assert record.instruction == original.hindsight_instruction != original.instruction
        assert record.source_steps.min() >= t and len(record.source_steps) == min(3, original.length - t)
        np.testing.assert_array_equal(record.states, original.states[record.source_steps])
        np.testing.assert_array_equal(record.next_states, original.next_states[record.source_steps])
        np.testing.assert_array_equal(record.actions, original.actions[record.source_steps])
        # the default held rule: achieved at the signal step and wherever the touched object's goal holds
        named = int(original.wrong_objects[t])
        holds = ((original.achieved_objects[record.source_steps] >> named) & 1).astype(bool)
        achieved = (record.source_steps == t) | holds
        np.testing.assert_array_equal(record.rewards, np.where(achieved, 0.0, -0.9).astype(np.float32))
        np.testing.assert_array_equal(record.success, achieved)


def test_per_frame_provenance_columns(mixed_colorshape, heir_dataset):
    source, out = LanroDataset(mixed_colorshape), LanroDataset(heir_dataset)
    method = out.column(s.RELABEL_METHOD)
    original = out.episode_bounds[source.num_episodes]
    assert (method[:original] == 0).all() and (method[original:] == s.METHODS.index("heir")).all()
    assert (out.column(s.RELABEL_SOURCE_EPISODE)[:original] == -1).all()
    assert (out.column(s.RELABEL_SOURCE_STEP)[:original] == -1).all()
    assert (out.column(s.RELABEL_SOURCE_STEP)[original:] >= 0).all()
    transitions = out.transitions()
    assert (transitions["method"][original:] == 1).all()


def test_provenance_metadata(mixed_colorshape, heir_dataset):
    source, out = LanroDataset(mixed_colorshape), LanroDataset(heir_dataset)
    assert out.content["parents"] == [
        {"name": source.name, "fingerprint": source.fingerprint, "how": "relabel heir"}
    ]
    assert out.content["source"] == {
        "kind": "relabel",
        "method": "heir",
        "params": {
            "strategy": "future",
            "k": 3,
            "reward_achieved": 0.0,
            "reward_other": -0.9,
            "seed": 0,
            "reward_rule": "held",
            "hindsight_prob": 1.0,
        },
    }
    assert out.vocabulary == source.vocabulary and out.content["env_id"] == source.content["env_id"]
    assert out.recompute_fingerprint() == out.fingerprint


def test_the_input_is_unchanged(mixed_colorshape, heir_dataset):
    source = LanroDataset(mixed_colorshape)
    assert source.recompute_fingerprint() == source.fingerprint
    assert json.loads((mixed_colorshape / s.LANRO_META_PATH).read_text())["fingerprint"] == source.fingerprint


def test_same_seed_same_dataset_other_seed_differs(mixed_colorshape, heir_dataset, tmp_path):
    future = ["--strategy", "future", "--k", 3]
    assert relabel("--in", mixed_colorshape, "--out", tmp_path / "again", *future) == 0
    assert LanroDataset(tmp_path / "again").fingerprint == LanroDataset(heir_dataset).fingerprint
    assert relabel("--in", mixed_colorshape, "--out", tmp_path / "seed1", *future, "--seed", 1) == 0
    assert LanroDataset(tmp_path / "seed1").fingerprint != LanroDataset(heir_dataset).fingerprint


def test_hindsight_prob_keeps_fewer_signals(mixed_colorshape, tmp_path):
    assert relabel("--in", mixed_colorshape, "--out", tmp_path / "none", "--hindsight-prob", 0) == 0
    out = LanroDataset(tmp_path / "none")
    assert out.num_episodes == LanroDataset(mixed_colorshape).num_episodes
    assert out.content["source"]["params"]["hindsight_prob"] == 0.0


def test_final_strategy(mixed_colorshape, tmp_path):
    command = ["--in", mixed_colorshape, "--out", tmp_path / "final", "--strategy", "final", "--k", 2]
    assert relabel(*command, "--relabel-reward", "signal") == 0
    out, source = LanroDataset(tmp_path / "final"), LanroDataset(mixed_colorshape)
    assert out.num_episodes > source.num_episodes
    for index in range(source.num_episodes, out.num_episodes):
        record = out.episode(index)
        t = source.episode(record.source_episode).hindsight_step
        assert record.source_steps.tolist() == list(range(max(0, t - 2), t + 1))
        assert record.rewards[-1] == 0.0 and (record.rewards[:-1] == np.float32(-0.9)).all()


def test_the_default_relabels_each_signals_whole_approach(mixed_colorshape, tmp_path):
    """Without --strategy and --k: every step from the episode's start to its signal step (final, k 50)."""
    assert relabel("--in", mixed_colorshape, "--out", tmp_path / "approach") == 0
    out, source = LanroDataset(tmp_path / "approach"), LanroDataset(mixed_colorshape)
    assert {"strategy": "final", "k": 50}.items() <= out.content["source"]["params"].items()
    assert out.num_episodes > source.num_episodes
    for index in range(source.num_episodes, out.num_episodes):
        record = out.episode(index)
        t = source.episode(record.source_episode).hindsight_step
        assert record.source_steps.tolist() == list(range(t + 1))
        assert record.rewards[-1] == 0.0 and record.success[-1]


def test_lerobot_loads_the_relabelled_tasks(hf_offline, mixed_colorshape, heir_dataset):
    assert import_lerobot_dataset() is not None, "the test set-up installs lerobot 0.4.4"
    ours, theirs = LanroDataset(heir_dataset), load_lerobot(heir_dataset)
    assert len(theirs) == ours.num_frames and theirs.num_episodes == ours.num_episodes
    first_relabelled = int(ours.episode_bounds[LanroDataset(mixed_colorshape).num_episodes])
    for index in (0, first_relabelled, len(theirs) - 1):
        item = theirs[index]
        record = ours.episode(int(item["episode_index"]))
        assert item["task"] == record.instruction
        assert float(item[s.REWARD]) == pytest.approx(float(ours.column(s.REWARD)[index]))
        assert int(item[s.RELABEL_SOURCE_EPISODE]) == int(ours.column(s.RELABEL_SOURCE_EPISODE)[index])


@pytest.mark.parametrize(
    ("extra", "message"),
    [
        (["--k", "0"], "--k: 0 is too small: use an integer of at least 1"),
        (["--hindsight-prob", "2"], "--hindsight-prob: 2 is out of range: use a number in [0, 1]"),
        (["--model", "runs/x"], "--model does not apply to --with heir"),
        (["--reward-other", "nan"], "--reward-other: nan is not a finite number"),
    ],
)
def test_bad_arguments(mixed_colorshape, tmp_path, capsys, extra, message):
    assert relabel("--in", mixed_colorshape, "--out", tmp_path / "x", *extra) == 2
    assert message in capsys.readouterr().err
    assert not (tmp_path / "x").exists()


def test_existing_output_is_left_alone(mixed_colorshape, heir_dataset, capsys):
    before = LanroDataset(heir_dataset).fingerprint
    assert relabel("--in", mixed_colorshape, "--out", heir_dataset, "--seed", 5) == 1
    assert "already exists" in capsys.readouterr().err
    assert LanroDataset(heir_dataset).fingerprint == before


def test_input_as_output_and_missing_input(mixed_colorshape, tmp_path, capsys):
    assert relabel("--in", mixed_colorshape, "--out", mixed_colorshape, "--overwrite") == 1
    assert "--out is the input dataset" in capsys.readouterr().err
    assert relabel("--in", tmp_path / "nowhere", "--out", tmp_path / "y") == 1
    assert "no dataset" in capsys.readouterr().err


def test_camera_frames_are_copied_into_relabelled_transitions(tmp_path):
    from lanro.collect.collector import collect
    from lanro.collect.config import CollectConfig

    config = CollectConfig(
        mode="default",
        episodes=2,
        policy="wrong-object",
        seed=2,
        hindsight_prob=1.0,
        camera="front",
        camera_height=24,
        camera_width=32,
    )
    collect(config, tmp_path / "cam")
    assert relabel("--in", tmp_path / "cam", "--out", tmp_path / "cam-heir", "--strategy", "final") == 0
    source, out = LanroDataset(tmp_path / "cam"), LanroDataset(tmp_path / "cam-heir")
    assert out.num_episodes == 4
    for index in (2, 3):
        record = out.episode(index, images=True)
        original = source.episode(record.source_episode, images=True)
        np.testing.assert_array_equal(record.images["front"], original.images["front"][record.source_steps])
