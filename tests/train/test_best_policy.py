"""The policy of a run's best evaluation is kept in ``checkpoints/best``: the rule (a strictly better
evaluation replaces it), offline and online runs end to end, resume, and lanro-eval loading it."""

import json

import pytest

from lanro.agent.checkpoint import load_agent
from lanro.eval.cli import main as evaluate
from lanro.runtime.run_dir import RunDirectory, RunError, resolve_checkpoint
from lanro.train.cli import main as train
from tests.train.test_trainers import OFFLINE, ONLINE, metrics


def _write(marker: str):
    return lambda directory: (directory / "marker.txt").write_text(marker)


def test_a_strictly_better_evaluation_replaces_the_kept_policy(tmp_path):
    run = RunDirectory.create(tmp_path / "run", {"trainer": "offline"})
    assert run.best_record() is None
    offers = [(0.2, "a"), (0.5, "b"), (0.5, "c"), (0.3, "d"), (0.55, "e"), (0.0, "f")]
    kept = [
        run.keep_if_best(success, _write(marker), {"updates": index})
        for index, (success, marker) in enumerate(offers)
    ]
    assert kept == [True, True, False, False, True, False]
    record = run.best_record()
    assert (record["eval_success"], record["updates"]) == (0.55, 4)
    assert (run.best / "marker.txt").read_text() == "e"
    assert [p.name for p in run.best.parent.iterdir()] == ["best"]  # nothing left beside it


def test_an_edited_kept_policy_is_refused_with_the_way_out(tmp_path):
    run = RunDirectory.create(tmp_path / "run", {"trainer": "offline"})
    run.keep_if_best(0.4, _write("a"), {"updates": 1})
    (run.best / "marker.txt").write_text("b")
    with pytest.raises(RunError, match=r"kept best policy .* is damaged .*marker.txt differs.*remove"):
        run.best_record()
    with pytest.raises(RunError, match="kept best policy"):
        run.keep_if_best(0.9, _write("c"), {"updates": 2})


def _first_best(rows: list[dict]) -> dict:
    return max(rows, key=lambda row: (row["eval_success"], -row["updates"]))


def test_offline_keeps_the_best_evaluations_policy_and_lanro_eval_loads_it(noisy_default, tmp_path, capsys):
    out = tmp_path / "run"
    options = [*OFFLINE, "--eval-every", "10", "--eval-episodes", "4"]
    assert train(["--offline", "--dataset", str(noisy_default), *options, "--out", str(out)]) == 0
    said = capsys.readouterr().out
    rows = metrics(out)
    best = _first_best(rows)
    record = RunDirectory(out).best_record()
    assert (record["updates"], record["eval_success"]) == (best["updates"], best["eval_success"])
    agent, _ = load_agent(resolve_checkpoint(out / "checkpoints" / "best"))
    assert agent.updates == best["updates"]
    assert f"the best evaluation, {best['eval_success']:.2f} at update {best['updates']}" in said
    assert f"lanro-eval --policy {out / 'checkpoints' / 'best'}" in said
    summary = tmp_path / "eval"
    argv = ["--policy", str(out / "checkpoints" / "best"), "--episodes", "2", "--out", str(summary)]
    assert evaluate(argv) == 0
    assert json.loads((summary / "summary.json").read_text())["episodes"] == 2


def test_a_resumed_run_keeps_the_same_best_policy_as_a_straight_one(noisy_default, tmp_path):
    options = [*OFFLINE, "--eval-every", "10", "--eval-episodes", "4"]
    straight, split = tmp_path / "straight", tmp_path / "split"
    assert train(["--offline", "--dataset", str(noisy_default), *options, "--out", str(straight)]) == 0
    first = [*options]
    first[1] = "30"  # --steps 30, then resumed to 60
    assert train(["--offline", "--dataset", str(noisy_default), *first, "--out", str(split)]) == 0
    assert train(["--resume", str(split), "--steps", "60"]) == 0  # extended as a user would
    records = [RunDirectory(run).best_record() for run in (straight, split)]
    assert records[0] == records[1]  # the same evaluation, and the same files (their hashes)


def test_online_keeps_the_best_epochs_policy(tmp_path):
    out = tmp_path / "run"
    argv = ["--online", "--mode", "default", *ONLINE, "--workers", "0", "--epochs", "2", "--out", str(out)]
    assert train(argv) == 0
    best = max(metrics(out), key=lambda row: (row["eval_success"], -row["epoch"]))
    record = RunDirectory(out).best_record()
    assert (record["epoch"], record["env_steps"]) == (best["epoch"], best["env_steps"])
    assert sorted(p.name for p in (out / "checkpoints" / "best").iterdir()) == ["agent", "progress.json"]
