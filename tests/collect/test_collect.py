"""lanro-collect: determinism, worker independence, refusal to overwrite, kill -9 and resume."""

import json
import os
import signal
import subprocess
import sys
import time
from pathlib import Path

import pytest

from lanro.collect.cli import main
from lanro.collect.collector import collect, partial_dir
from lanro.collect.config import CollectConfig
from lanro.datasets.errors import DatasetError
from lanro.datasets.reader import LanroDataset

CONFIG = CollectConfig(mode="shape", episodes=10, policy="noisy-expert", seed=11, hindsight_prob=1.0)


def fingerprint(path: Path) -> str:
    return json.loads((path / "meta" / "lanro.json").read_text())["fingerprint"]


def test_same_arguments_give_the_same_fingerprint_and_one_or_two_workers_agree(tmp_path):
    one = collect(CONFIG, tmp_path / "one", workers=1)
    again = collect(CONFIG, tmp_path / "again", workers=1)
    two = collect(CONFIG, tmp_path / "two", workers=2)
    assert one.fingerprint == again.fingerprint == two.fingerprint
    assert LanroDataset(tmp_path / "two").recompute_fingerprint() == one.fingerprint
    other = collect(CollectConfig(**{**CONFIG.to_dict(), "seed": 12}), tmp_path / "other")
    assert other.fingerprint != one.fingerprint


def test_refuses_to_overwrite_unless_told(tmp_path, capsys):
    out = tmp_path / "ds"
    args = ["--mode", "default", "--episodes", "3", "--policy", "expert", "--out", str(out)]
    assert main(args) == 0
    before = fingerprint(out)
    (out / "marker").write_text("user data")
    assert main([*args, "--seed", "5"]) == 1
    assert "already exists" in capsys.readouterr().err
    assert (out / "marker").exists() and fingerprint(out) == before
    assert main([*args, "--seed", "5", "--overwrite"]) == 1  # the user's file would go with it
    assert "holds files the toolkit did not write (marker)" in capsys.readouterr().err
    assert (out / "marker").read_text() == "user data" and fingerprint(out) == before
    (out / "marker").unlink()
    assert main([*args, "--seed", "5", "--overwrite"]) == 0
    assert fingerprint(out) != before


def test_bad_arguments_fail_with_one_line(tmp_path, capsys):
    with pytest.raises(SystemExit) as stop:
        main(["--episodes", "0", "--out", str(tmp_path / "x")])
    assert stop.value.code == 2
    err = capsys.readouterr().err
    assert "--episodes: 0 is too small: use an integer of at least 1" in err and len(err.splitlines()) == 1
    with pytest.raises(SystemExit):
        main(["--mode", "colour", "--out", str(tmp_path / "x")])
    assert not (tmp_path / "x").exists()


def test_summary_paragraph(tmp_path, capsys):
    assert (
        main(["--episodes", "4", "--policy", "wrong-object", "--hindsight", "--out", str(tmp_path / "w")])
        == 0
    )
    out = capsys.readouterr().out
    assert "Collected 4 episodes (200 frames)" in out and "expert signal in 100.0% of episodes" in out
    assert str(tmp_path / "w") in out


def test_resume_requires_the_same_arguments(tmp_path):
    out = tmp_path / "ds"
    work = partial_dir(out)
    (work / "shards").mkdir(parents=True)
    (work / "shards" / "shard-000000000.npz").write_bytes(b"saved")
    (work / "collect.json").write_text(json.dumps({"config": CONFIG.to_dict(), "shard_size": 5}))
    changed = CollectConfig(**{**CONFIG.to_dict(), "episodes": 20})
    with pytest.raises(DatasetError, match="other arguments \\(episodes\\)"):
        collect(changed, out, resume=True)
    with pytest.raises(DatasetError, match="pass --resume"):
        collect(CONFIG, out)


def test_kill_9_then_resume_gives_the_uninterrupted_fingerprint(tmp_path):
    config = CollectConfig(mode="default", episodes=40, policy="mixed", seed=2, hindsight_prob=0.25)
    reference = collect(config, tmp_path / "reference", workers=1)
    out = tmp_path / "killed"
    args = [
        "--mode",
        "default",
        "--episodes",
        "40",
        "--policy",
        "mixed",
        "--seed",
        "2",
        "--hindsight-prob",
        "0.25",
        "--workers",
        "2",
        "--out",
        str(out),
    ]
    env = {**os.environ, "LANRO_NO_PROGRESS": "1"}
    process = subprocess.Popen(
        [sys.executable, "-m", "lanro.collect.cli", *args],
        env=env,
        stdout=subprocess.DEVNULL,
        stderr=subprocess.DEVNULL,
        start_new_session=True,
    )
    shards = partial_dir(out) / "shards"
    deadline = time.time() + 120
    while time.time() < deadline and len(list(shards.glob("shard-*.npz"))) < 2:
        time.sleep(0.05)
    os.killpg(process.pid, signal.SIGKILL)  # the collector and its workers, mid-collection
    process.wait()
    done = len(list(shards.glob("shard-*.npz")))
    assert 2 <= done < 8, f"killed after {done} of 8 shards"
    assert not out.exists()
    with pytest.raises(DatasetError, match="interrupted collection"):
        collect(config, out)
    summary = collect(config, out, workers=2, resume=True)
    assert summary.resumed_shards >= 2
    assert summary.fingerprint == reference.fingerprint
    assert not partial_dir(out).exists()
