"""Online training and policy evaluation with Ray actors as rollout workers, on a real local Ray
instance: the same episodes, so the same metrics and reports, as with local worker processes."""

import json

import pytest

from lanro.eval.cli import main as evaluate
from lanro.train.cli import main as train

ONLINE = ["--online", "--mode", "default", "--hindsight", "heir", "--hindsight-prob", "1", "--epochs", "2"]
ONLINE += ["--cycles", "2", "--episodes-per-worker", "2", "--updates-per-cycle", "3", "--batch-size", "64"]
ONLINE += ["--eval-episodes", "4", "--replay-size", "5000", "--threads", "1", "--workers", "2"]


def rows(path):
    lines = (path / "metrics.jsonl").read_text().splitlines()
    return [{k: v for k, v in json.loads(line).items() if k != "seconds"} for line in lines]


@pytest.fixture(scope="module")
def local_run(tmp_path_factory):
    out = tmp_path_factory.mktemp("local") / "run"
    assert train([*ONLINE, "--out", str(out)]) == 0
    return out


def test_online_training_with_ray_actors_equals_local_workers(ray_local, local_run, tmp_path):
    out = tmp_path / "ray"
    assert train([*ONLINE, "--backend", "ray", "--out", str(out)]) == 0
    assert rows(out) == rows(local_run)
    assert json.loads((out / "config.json").read_text())["backend"] == "ray"


@pytest.mark.slow  # a Ray actor killed and restarted: 7-12 s; the default suite is near its budget
def test_a_killed_rollout_actor_is_restarted(ray_local, local_run, tmp_path, kill_when_busy):
    out = tmp_path / "ray"
    with kill_when_busy("ray::EpisodeActor.run") as killed:
        assert train([*ONLINE, "--backend", "ray", "--out", str(out)]) == 0
    assert killed
    assert rows(out) == rows(local_run)


def test_policy_evaluation_on_ray_equals_local(ray_local, local_run, tmp_path):
    common = ["--policy", str(local_run), "--episodes", "12", "--json"]
    assert evaluate([*common, "--out", str(tmp_path / "local")]) == 0
    assert evaluate([*common, "--backend", "ray", "--workers", "2", "--out", str(tmp_path / "ray")]) == 0
    local = json.loads((tmp_path / "local" / "summary.json").read_text())
    remote = json.loads((tmp_path / "ray" / "summary.json").read_text())
    assert remote == local and local["episodes"] == 12


def test_ray_options_need_the_ray_backend(local_run, capsys):
    assert evaluate(["--policy", str(local_run), "--address", "auto"]) == 2
    assert "--address does not apply without --backend ray" in capsys.readouterr().err
