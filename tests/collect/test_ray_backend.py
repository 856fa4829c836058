"""lanro-collect --backend ray on a real local Ray instance: the same dataset as the local backend,
a killed actor's shard rolled out again without duplicates or losses, clean shutdown, clear errors."""

import json
import os
import subprocess
import sys
import time

import pytest

from lanro.collect.cli import main
from lanro.collect.collector import collect
from lanro.collect.config import CollectConfig

CONFIG = CollectConfig(mode="colorshape", episodes=60, policy="noisy-expert", seed=5, hindsight_prob=1.0)


def test_no_cluster_at_the_address_is_one_clear_error_and_writes_nothing(tmp_path, find_processes):
    # first in this file, before the shared instance starts: --address auto then finds no cluster
    if find_processes("gcs_server", anywhere=True):
        pytest.skip("a Ray instance is running on this machine, so --address auto would find it")
    env = {**os.environ, "LANRO_NO_PROGRESS": "1", "RAY_TMPDIR": str(tmp_path / "ray"), "RAY_ADDRESS": ""}
    (tmp_path / "ray").mkdir()
    command = [sys.executable, "-m", "lanro.collect.cli", "--episodes", "2", "--backend", "ray"]
    command += ["--address", "auto", "--out", str(tmp_path / "x")]
    result = subprocess.run(command, capture_output=True, text=True, timeout=120, env=env)
    assert result.returncode == 1
    last = result.stderr.strip().splitlines()[-1]
    assert last.startswith("lanro-collect: error: no Ray cluster at --address auto")
    assert "ray start --head" in last
    assert not (tmp_path / "x").exists() and not list(tmp_path.glob(".x.*"))


@pytest.fixture(scope="module")
def local_reference(tmp_path_factory):
    """The same collection with the local backend."""
    return collect(CONFIG, tmp_path_factory.mktemp("local") / "ds", workers=2)


def test_ray_gives_the_fingerprint_of_a_local_collection(ray_local, local_reference, tmp_path):
    summary = collect(CONFIG, tmp_path / "ray", workers=2, backend="ray")
    assert summary.fingerprint == local_reference.fingerprint
    assert summary.episodes == 60 and summary.frames == local_reference.frames
    assert ray_local.is_initialized()  # an instance the caller started is left running


@pytest.mark.slow  # a Ray actor killed and restarted: 7-12 s; the default suite is near its budget
def test_a_killed_actor_is_restarted_and_its_shard_redone(
    ray_local, local_reference, tmp_path, kill_when_busy
):
    with kill_when_busy("ray::ShardCollector.collect") as killed:
        summary = collect(CONFIG, tmp_path / "ray", workers=2, backend="ray")
    assert killed, "no collecting actor was found to kill"
    assert summary.fingerprint == local_reference.fingerprint
    assert summary.episodes == 60


@pytest.mark.slow  # 11 s of Ray start and shutdown; the default suite is near its budget
def test_a_private_instance_is_shut_down_cleanly(tmp_path, find_processes):
    before = set(find_processes("ray::ShardCollector"))
    out = tmp_path / "ds"
    command = [sys.executable, "-m", "lanro.collect.cli", "--mode", "default", "--episodes", "6"]
    command += ["--backend", "ray", "--workers", "2", "--out", str(out)]
    result = subprocess.run(
        command, capture_output=True, text=True, timeout=300, env={**os.environ, "LANRO_NO_PROGRESS": "1"}
    )
    assert result.returncode == 0, result.stderr
    assert "Collected 6 episodes" in result.stdout
    assert json.loads((out / "meta" / "lanro.json").read_text())["fingerprint"]
    time.sleep(1.0)
    assert set(find_processes("ray::ShardCollector")) <= before  # no actor outlives the command
    assert not list(tmp_path.glob(".ds.*"))  # no shard directory left behind


def test_address_without_ray_backend_is_refused(tmp_path, capsys):
    assert main(["--episodes", "2", "--address", "auto", "--out", str(tmp_path / "x")]) == 2
    assert "--address needs --backend ray" in capsys.readouterr().err


def test_the_toolkits_ray_workers_run_at_normal_priority():
    """Ray starts workers at niceness 15, where any other work on the node starves them (docs/cluster.md);
    a session the toolkit starts runs them at 0, as its local worker processes."""
    script = (
        "import os\n"
        "from lanro.runtime.cluster import ray_session\n"
        "with ray_session(None, num_cpus=1) as ray:\n"
        "    print('niceness', ray.get(ray.remote(num_cpus=1)(lambda: os.nice(0)).remote()))\n"
    )
    result = subprocess.run([sys.executable, "-c", script], capture_output=True, text=True, timeout=300)
    assert result.returncode == 0, result.stderr
    assert "niceness 0" in result.stdout.splitlines()
