"""The last edge cases of the hostile sweep: a resume of nothing, writes onto what is not a file,
evaluations that replace an earlier one, ``--overwrite`` next to a user's own files, outputs that two
commands write at once, episodes reaching a dataset or a run twice, and messages that must name the
user's own option and the fix that applies."""

from __future__ import annotations

import dataclasses
import json
import os
import shutil
import signal
import stat
import subprocess
import sys
import time
from pathlib import Path

import numpy as np
import pytest

from lanro.collect.cli import main as collect
from lanro.collect.collector import collect as collect_episodes
from lanro.collect.collector import partial_dir
from lanro.datasets.cli import main as data
from lanro.datasets.provenance import dataset_metadata
from lanro.datasets.reader import LanroDataset
from lanro.datasets.writer import DatasetWriter
from lanro.demo import main as demo
from lanro.eval.cli import main as evaluate
from lanro.relabel.cli import main as relabel
from lanro.train.cli import main as train
from tests.reliability.checks import hidden_leftovers, refused, snapshot
from tests.reliability.conftest import SMALL
from tests.reliability.test_data_safety import hold_lock
from tests.reliability.test_faults import mount_tiny

OFFLINE = ["--offline", "--steps", "2", "--eval-every", "1", "--eval-episodes", "1", "--batch-size", "16"]


# --- a resume of nothing -------------------------------------------------------------------------------


def test_a_resume_of_an_empty_path_starts_nothing(tmp_path, capsys, monkeypatch):
    monkeypatch.chdir(tmp_path)
    refused(capsys, train, ["--resume", ""], 2, "argument --resume: an empty value")
    assert list(tmp_path.iterdir()) == []


@pytest.mark.parametrize("removed", ["checkpoints", "checkpoints/latest"])
def test_a_run_whose_checkpoint_is_gone_is_not_started_again(work, capsys, removed):
    run = work / "run"  # two evaluations logged, each followed by its checkpoint
    shutil.rmtree(run / removed)
    metrics = (run / "metrics.jsonl").read_text()
    refused(capsys, train, ["--resume", run], 1, "is missing though 2 evaluations of the run were logged")
    assert (run / "metrics.jsonl").read_text() == metrics


def test_a_config_edited_after_its_checkpoint_is_refused_on_resume(work, capsys):
    path = work / "run" / "config.json"
    config = json.loads(path.read_text())
    path.write_text(json.dumps({**config, "seed": 7}, indent=2))
    refused(capsys, train, ["--resume", work / "run"], 1, "config.json was edited after the checkpoint")


def test_a_collection_killed_before_its_first_shard_resumes_from_its_first_episode(tmp_path):
    reference = collect_episodes(SMALL, tmp_path / "reference").fingerprint
    out = tmp_path / "target" / "ds"
    argv = ["--episodes", "6", "--policy", "mixed", "--seed", "21", "--hindsight-prob", "1", "--out", out]
    env = {**os.environ, "LANRO_NO_PROGRESS": "1"}
    process = subprocess.Popen(
        [sys.executable, "-m", "lanro.collect.cli", *map(str, argv)], env=env, stderr=subprocess.PIPE
    )
    state = partial_dir(out) / "collect.json"
    deadline = time.monotonic() + 120
    while not state.is_file():
        assert process.poll() is None and time.monotonic() < deadline, "the collection never started"
        time.sleep(0.01)
    process.send_signal(signal.SIGKILL)
    process.wait()
    for shard in (partial_dir(out) / "shards").glob("*"):  # killed before its first shard
        shard.unlink()
    assert not out.exists()
    assert collect([*map(str, argv), "--resume"]) == 0
    assert LanroDataset(out).fingerprint == reference
    assert hidden_leftovers(out.parent) == []


def test_a_resume_of_no_collection_leaves_nothing(tmp_path, capsys):
    out = tmp_path / "ds"
    refused(capsys, collect, ["--episodes", "2", "--out", out, "--resume"], 1, "nothing to resume")
    assert list(tmp_path.iterdir()) == []


# --- writes onto what is not a regular file ---------------------------------------------------------------


@pytest.mark.parametrize("node", ["fifo", "device"])
def test_a_plot_never_replaces_a_fifo_or_a_device_node(work, tmp_path, capsys, node):
    target = tmp_path / "node"
    if node == "fifo":
        os.mkfifo(target)
    else:
        try:  # a character device of the kind of /dev/full, made here (never the system's own)
            os.mknod(target, 0o600 | stat.S_IFCHR, os.makedev(1, 7))
        except PermissionError:
            pytest.skip("making a device node needs root")
    argv = ["--compare", work / "run", "--plot", target, "--overwrite"]
    refused(capsys, evaluate, argv, 1, "is not a regular file")
    kind = stat.S_ISFIFO if node == "fifo" else stat.S_ISCHR
    assert kind(os.lstat(target).st_mode)


# --- an earlier evaluation is never replaced unasked -----------------------------------------------------


def test_videos_without_out_go_to_a_folder_of_their_own(work, tmp_path, capsys, monkeypatch):
    monkeypatch.chdir(tmp_path)
    run = work / "run"
    assert evaluate(["--policy", str(run), "--episodes", "2", "--video", "2"]) == 0
    folder = tmp_path / "evals" / "run-seed0"
    first = snapshot(folder)
    assert sorted(p.name for p in (folder / "videos").iterdir())[0].startswith("episode-000")
    assert len(list((folder / "videos").iterdir())) == 2
    refused(capsys, evaluate, ["--policy", run, "--episodes", "1", "--video", "1"], 1, "already exists")
    assert snapshot(folder) == first
    assert evaluate(["--policy", str(run), "--episodes", "1", "--video", "1", "--overwrite"]) == 0
    assert len(list((folder / "videos").iterdir())) == 1  # no video of the earlier evaluation is left
    report = json.loads((folder / "summary.json").read_text())
    assert report["episodes"] == 1 and [Path(v).parent for v in report["videos"]] == [
        Path("evals/run-seed0/videos")
    ]
    assert evaluate(["--policy", str(run), "--episodes", "1", "--video", "1", "--seed", "1"]) == 0
    assert (tmp_path / "evals" / "run-seed1" / "summary.json").is_file()  # another seed set: its own


# --- --overwrite never deletes a user's file -------------------------------------------------------------


def _replacements(work: Path) -> dict[str, tuple]:
    """(command, argv that replaces the target with --overwrite, the target)."""
    out = work / "target"
    return {
        "collect": (collect, ["--episodes", "2", "--out", out, "--overwrite"], out),
        "relabel": (
            relabel,
            ["--with", "heir", "--in", work / "def-small", "--out", out, "--overwrite"],
            out,
        ),
        "merge": (data, ["merge", work / "def-small", work / "def-other", "--out", out, "--overwrite"], out),
        "train": (
            train,
            [*OFFLINE, "--dataset", work / "def-small", "--out", work / "run", "--overwrite"],
            work / "run",
        ),
        "record": (
            train,
            [
                *"--online --epochs 1 --cycles 1 --episodes-per-worker 1 --updates-per-cycle 1".split(),
                "--batch-size",
                "16",
                "--workers",
                "0",
                "--eval-episodes",
                "1",
                "--out",
                work / "new-run",
                "--record",
                out,
                "--overwrite",
            ],
            out,
        ),
        "save-model": (
            relabel,
            [
                "--with",
                "hipss",
                "--in",
                work / "def-expert",
                "--out",
                out,
                "--save-model",
                work / "hipss",
                "--overwrite",
            ],
            work / "hipss",
        ),
        "eval": (evaluate, ["--policy", work / "run", "--episodes", "1", "--out", out, "--overwrite"], out),
    }


@pytest.mark.parametrize("name", list(_replacements(Path("w"))))
def test_overwrite_refuses_a_folder_that_holds_a_users_file(work, capsys, name):
    main, argv, target = _replacements(work)[name]
    if not target.exists():  # a dataset or an evaluation the toolkit wrote there before
        if name == "eval":
            assert evaluate(["--policy", str(work / "run"), "--episodes", "1", "--out", str(target)]) == 0
        else:
            shutil.copytree(work / "def-small", target)
    (target / "notes.txt").write_text("mine")
    before = snapshot(target)
    refused(capsys, main, argv, 1, "holds files the toolkit did not write (notes.txt)")
    assert snapshot(target) == before
    (target / "notes.txt").unlink()
    capsys.readouterr()
    if name not in ("record", "save-model"):  # the costly ones: refusing is what they are here for
        assert main([str(a) for a in argv]) == 0, capsys.readouterr().err  # once it holds only its own


def test_a_users_file_inside_a_datasets_meta_folder_is_named_too(work, capsys):
    shutil.copytree(work / "def-small", work / "target")
    (work / "target" / "meta" / "my-plot.py").write_text("print()")
    argv = ["--episodes", "2", "--out", work / "target", "--overwrite"]
    refused(capsys, collect, argv, 1, "(meta/my-plot.py)")


# --- one writer of each output -----------------------------------------------------------------------


@pytest.mark.parametrize("what", ["eval", "plot", "demo"])
def test_a_second_writer_of_an_output_is_refused_at_once(work, capsys, what):
    target = work / "target"
    argv = {
        "eval": (evaluate, ["--policy", work / "run", "--episodes", "1", "--out", target]),
        "plot": (evaluate, ["--compare", work / "run", "--plot", target]),
        "demo": (demo, ["--quick", "--out", target]),
    }[what]
    holder = hold_lock(target)
    try:
        refused(capsys, argv[0], argv[1], 1, f"in use by another lanro command (process {holder.pid})")
    finally:
        holder.kill()
        holder.wait()
    assert not target.exists()


@pytest.mark.parametrize("inside", ["def-small", "run"])
def test_the_demo_never_writes_inside_a_dataset_or_a_run(work, capsys, inside):
    before = snapshot(work / inside)
    refused(capsys, demo, ["--quick", "--out", work / inside / "demo"], 1, "lies inside the")
    assert snapshot(work / inside) == before


# --- episodes counted twice --------------------------------------------------------------------------


def test_episodes_that_would_count_twice_are_refused(work, capsys):
    assert relabel(["--with", "heir", "--in", str(work / "def-small"), "--out", str(work / "heir")]) == 0
    refused(
        capsys,
        relabel,
        ["--with", "heir", "--in", work / "heir", "--out", work / "twice"],
        1,
        "already holds relabelled episodes",
    )
    argv = [*OFFLINE, "--dataset", work / "def-small", "--dataset", work / "heir", "--out", work / "r"]
    refused(capsys, train, argv, 1, "the second was derived from the first")
    merged = work / "merged"
    assert data(["merge", str(work / "def-small"), str(work / "def-other"), "--out", str(merged)]) == 0
    refused(
        capsys,
        data,
        ["merge", work / "merged", work / "def-other", "--out", work / "m2"],
        1,
        "hold the same episodes",
    )
    # two steps down, the lineage still tells: the relabelled copy of the merge holds def-small's episodes
    assert relabel(["--with", "heir", "--in", str(merged), "--out", str(work / "merged-heir")]) == 0
    argv = [*OFFLINE, "--dataset", work / "merged-heir", "--dataset", work / "def-small", "--out", work / "r"]
    refused(capsys, train, argv, 1, "the first was derived from the second")
    for name in ("twice", "r", "m2"):
        assert not (work / name).exists()


# --- numbers a dataset cannot hold ---------------------------------------------------------------------


def test_a_dataset_with_a_non_finite_value_is_refused_naming_the_column(work, tmp_path, capsys):
    source = LanroDataset(work / "def-small")
    metadata = dataset_metadata(source.environment, {"kind": "collect"}, "test")
    out = tmp_path / "nan"
    with DatasetWriter(out, source.shapes, metadata) as writer:
        for index in range(source.num_episodes):
            record = source.episode(index)
            if index == 1:
                rewards = record.rewards.copy()
                rewards[3] = np.nan
                record = dataclasses.replace(record, rewards=rewards)
            writer.add(record)
        writer.close()
    refused(capsys, train, [*OFFLINE, "--dataset", out, "--out", tmp_path / "r"], 1, "column next.reward")
    assert not (tmp_path / "r").exists()


# --- messages that name the user's option and the fix that applies ------------------------------------


@pytest.mark.parametrize(
    ("main", "argv", "option"),
    [
        (collect, ["--episodes", "1", "--out", ""], "--out"),
        (data, ["export", "{w}/def-small", "--out", "{w}/x", "--dataset-id", ""], "--dataset-id"),
        (train, ["--online", "--out", " "], "--out"),
        (evaluate, ["--policy", "{w}/run", "--out", ""], "--out"),
        (relabel, ["--with", "heir", "--in", "", "--out", "{w}/x"], "--in"),
    ],
    ids=["collect-out", "export-dataset-id", "train-out-blank", "eval-out", "relabel-in"],
)
def test_an_empty_name_is_refused_not_taken_as_not_given(work, capsys, main, argv, option):
    argv = [a.format(w=work) for a in argv]
    refused(capsys, main, argv, 2, f"argument {option}: an empty value")
    assert not (work / "x").exists()


def test_eval_workers_beyond_the_episodes_are_capped(work, capsys):
    assert evaluate(["--policy", str(work / "run"), "--episodes", "2", "--workers", "64", "--json"]) == 0
    assert json.loads(capsys.readouterr().out)["episodes"] == 2


def test_options_are_never_abbreviated(work, capsys):
    argv = ["--with", "heir", "--in", work / "def-small", "--out", work / "o", "--mode", "color"]
    refused(capsys, relabel, argv, 2, "unrecognized arguments: --mode")


def test_out_on_a_folder_that_is_not_a_run_does_not_suggest_resume(work, capsys):
    (work / "mine").mkdir()
    (work / "mine" / "notes.txt").write_text("mine")
    line = refused(
        capsys, train, [*OFFLINE, "--dataset", work / "def-small", "--out", work / "mine"], 1, "is not a run"
    )
    assert "--resume" not in line


@pytest.mark.parametrize("command", ["eval", "collect"])
def test_a_damaged_checkpoint_read_by_eval_or_collect_has_their_fix(work, capsys, command):
    (work / "run" / "checkpoints" / "latest" / "progress.json").write_text("null")
    main, argv = {
        "eval": (evaluate, ["--policy", work / "run", "--episodes", "1"]),
        "collect": (
            collect,
            ["--policy", "checkpoint", "--checkpoint", work / "run", "--episodes", "1", "--out", work / "o"],
        ),
    }[command]
    line = refused(capsys, main, argv, 1, "give another checkpoint")
    assert "--overwrite" not in line and "resume" not in line


def test_a_parent_that_is_a_file_is_named_as_such(work, tmp_path, capsys):
    (tmp_path / "a-file").write_text("x")
    argv = ["--episodes", "1", "--out", tmp_path / "a-file" / "deeper" / "ds"]
    line = refused(capsys, collect, argv, 1, "a parent of the path is a file")
    assert "File exists" not in line


def test_merging_two_modes_says_the_mode_differs(work, capsys):
    refused(
        capsys, data, ["merge", work / "def-small", work / "color", "--out", work / "m"], 1, "mode differs"
    )


def test_a_read_only_folder_is_named_not_the_lock_file(work, tmp_path, capsys):
    disk = tmp_path / "disk"
    if not mount_tiny(disk, "1m", ",ro"):
        pytest.skip("mounting a tmpfs needs root")
    try:
        line = refused(capsys, collect, ["--episodes", "1", "--out", disk / "ds"], 1, "Read-only file system")
        assert ".lock" not in line and str(disk) in line
    finally:
        subprocess.run(["umount", str(disk)], check=False)


def test_an_address_without_a_port_gets_the_forms_that_work(work, capsys):
    argv = ["--episodes", "1", "--backend", "ray", "--address", "localhost", "--out", work / "o"]
    refused(capsys, collect, argv, 2, "give auto (the cluster this machine joined)")


def test_a_configurations_error_is_named_as_the_option_it_came_from(capsys):
    """Configurations speak of their settings (``replay_size``); the command names its option."""
    from lanro.commands import run_command
    from lanro.settings import SettingError
    from lanro.train.config import OnlineConfig

    def body() -> int:
        OnlineConfig(replay_size=0)
        return 0

    assert run_command("lanro-train", body) == 2
    assert capsys.readouterr().err.strip() == "lanro-train: error: --replay-size: 0: must be at least 1"
    with pytest.raises(SettingError, match=r"^replay_size: 0: must be at least 1$"):
        OnlineConfig(replay_size=0)
