"""The ``held`` reward rule of dataset relabelling (`lanro-relabel --relabel-reward held`): collected
datasets record what each step achieved, and relabelled rewards are the ones the environment itself
gives the relabelled goal, checked by replaying the recorded actions in real PyBullet."""

import dataclasses

import numpy as np
import pytest

from lanro.collect.episodes import check_shard
from lanro.datasets import schema as s
from lanro.datasets.errors import DatasetError
from lanro.datasets.provenance import dataset_metadata
from lanro.datasets.reader import LanroDataset
from lanro.datasets.writer import DatasetWriter
from lanro.env import LanroEnv
from lanro.hindsight.relabelling import REWARD_ACHIEVED, REWARD_OTHER
from lanro.relabel.cli import main
from tests.cli import exit_code
from tests.conftest import MIXED_COLORSHAPE


def relabel(*args):
    return exit_code(main, ["--with", "heir", *args])


def env_rewards_for(env: LanroEnv, record, goal: int) -> np.ndarray:
    """The rewards the environment gives the recorded actions when object ``goal`` is the one named
    (the physics does not depend on which object is named)."""
    env.reset(seed=record.seed)
    env.task.episode = dataclasses.replace(env.task.episode, goal_index=goal)
    return np.array([env.step(action)[1] for action in record.actions])


@pytest.fixture(scope="module")
def source(mixed_colorshape):
    return LanroDataset(mixed_colorshape)


@pytest.fixture(scope="module")
def env(source):
    environment = LanroEnv(**source.environment.env_kwargs)
    yield environment
    environment.close()


@pytest.fixture(scope="module")
def relabelled(mixed_colorshape, tmp_path_factory):
    """The dataset relabelled with every step from the signal on, under each reward rule."""
    folder = tmp_path_factory.mktemp("held")
    out = {}
    for rule in ("signal", "held"):
        out[rule] = folder / f"cs-heir-{rule}"
        command = ["--in", mixed_colorshape, "--out", out[rule], "--strategy", "future", "--k", 50]
        assert relabel(*command, "--relabel-reward", rule) == 0
    return {rule: LanroDataset(path) for rule, path in out.items()}


def test_collected_datasets_record_what_each_step_achieved_and_touched(source, env):
    assert source.shapes.objects
    for index in range(source.num_episodes):
        record = source.episode(index)
        assert (record.wrong_objects >= 0).tolist() == record.wrong_contact.tolist()
        env.reset(seed=record.seed)
        goal = env.task.episode.goal_index
        # the episode's own goal is achieved exactly where the environment reported success
        assert ((record.achieved_objects >> goal) & 1).astype(bool).tolist() == record.success.tolist()


def test_held_rewards_are_the_environments_rewards_for_the_relabelled_goal(source, env, relabelled):
    held, signal = relabelled["held"], relabelled["signal"]
    assert held.num_episodes == signal.num_episodes > source.num_episodes
    checked = extra = 0
    for index in range(source.num_episodes, held.num_episodes):
        record, paper = held.episode(index), signal.episode(index)
        np.testing.assert_array_equal(record.source_steps, paper.source_steps)
        original = source.episode(record.source_episode)
        step = original.hindsight_step
        rewards = env_rewards_for(env, original, int(original.wrong_objects[step]))
        for frame, at in enumerate(record.source_steps):
            expected = REWARD_ACHIEVED if at == step or rewards[at] == 0 else REWARD_OTHER
            assert record.rewards[frame] == expected, (index, at)
            assert record.success[frame] == (expected == REWARD_ACHIEVED)
            assert paper.rewards[frame] == (REWARD_ACHIEVED if at == step else REWARD_OTHER)
            checked += 1
            extra += at != step and expected == REWARD_ACHIEVED
        # the per-step objects travel with the copied transitions
        np.testing.assert_array_equal(record.achieved_objects, original.achieved_objects[record.source_steps])
    assert checked > 30
    assert extra > 0, "no step after a signal held the relabelled goal: the test checks nothing new"
    assert held.content["source"]["params"]["reward_rule"] == "held"


def test_a_dataset_without_the_objects_is_refused_for_the_held_rule(source, tmp_path, capsys):
    old = tmp_path / "old-format"
    metadata = dataset_metadata(source.environment, {"kind": "collect"}, "test")
    with DatasetWriter(old, s.Shapes(state=source.shapes.state, action=source.shapes.action), metadata) as w:
        for index in range(source.num_episodes):
            w.add(dataclasses.replace(source.episode(index), achieved_objects=None, wrong_objects=None))
        w.close()
    out = tmp_path / "out"
    for rule in ([], ["--relabel-reward", "held"]):  # the default, and named
        assert relabel("--in", old, "--out", out, *rule) == 1
        error = capsys.readouterr().err.strip().splitlines()
        assert len(error) == 1 and "does not record" in error[0] and "--relabel-reward signal" in error[0]
        assert not out.exists()
    # the paper's rule still relabels it
    assert relabel("--in", old, "--out", out, "--relabel-reward", "signal") == 0
    assert not LanroDataset(out).shapes.objects


def test_a_shard_saved_without_the_objects_is_not_written_into_a_dataset(source):
    records = [dataclasses.replace(source.episode(0), achieved_objects=None)]
    with pytest.raises(DatasetError, match="pass --overwrite"):
        check_shard(records, dataclasses.replace(MIXED_COLORSHAPE, episodes=1), 0, 1)
