"""`lanro-train` end to end on real data and the real environment: offline, online, resume, record."""

import json
import shutil

import pytest

from lanro.agent.checkpoint import load_agent
from lanro.datasets.reader import LanroDataset
from lanro.runtime.evaluation import wilson_interval
from lanro.runtime.run_dir import RunDirectory
from lanro.train.cli import main

OFFLINE = [
    "--steps",
    "60",
    "--eval-every",
    "30",
    "--eval-episodes",
    "2",
    "--batch-size",
    "128",
    "--threads",
    "1",
]
ONLINE = [
    "--cycles",
    "2",
    "--episodes-per-worker",
    "1",
    "--updates-per-cycle",
    "3",
    "--batch-size",
    "64",
    "--eval-episodes",
    "2",
    "--replay-size",
    "5000",
    "--threads",
    "1",
]


def metrics(path):
    return [json.loads(line) for line in (path / "metrics.jsonl").read_text().splitlines()]


def test_offline_writes_a_reloadable_checkpoint_and_is_deterministic(noisy_default, tmp_path):
    for name in ("a", "b"):
        assert (
            main(["--offline", "--dataset", str(noisy_default), *OFFLINE, "--out", str(tmp_path / name)]) == 0
        )
    rows_a, rows_b = metrics(tmp_path / "a"), metrics(tmp_path / "b")
    assert [r["updates"] for r in rows_a] == [30, 60]
    strip = lambda rows: [{k: v for k, v in r.items() if k != "seconds"} for r in rows]  # noqa: E731
    assert strip(rows_a) == strip(rows_b)
    agent, meta = load_agent(RunDirectory(tmp_path / "a").agent_path)
    assert agent.updates == 60 and meta["vocabulary"] == LanroDataset(noisy_default).vocabulary
    config = json.loads((tmp_path / "a" / "config.json").read_text())
    assert config["trainer"] == "offline" and config["sac"]["bc_weight"] == 100.0
    assert config["bc_on"] == "achieving"  # the offline defaults: the approach-cloning learner
    assert config["dataset_fingerprints"] == [LanroDataset(noisy_default).fingerprint]


def test_offline_resume_continues_exactly(noisy_default, tmp_path):
    straight = tmp_path / "straight"
    assert main(["--offline", "--dataset", str(noisy_default), *OFFLINE, "--out", str(straight)]) == 0
    split = tmp_path / "split"
    first = [*OFFLINE]
    first[1] = "30"
    assert main(["--offline", "--dataset", str(noisy_default), *first, "--out", str(split)]) == 0
    config = json.loads((split / "config.json").read_text())
    config["steps"] = 60
    (split / "config.json").write_text(json.dumps(config))
    assert main(["--resume", str(split)]) == 0
    strip = lambda rows: [{k: v for k, v in r.items() if k != "seconds"} for r in rows]  # noqa: E731
    assert strip(metrics(split)) == strip(metrics(straight))


@pytest.mark.parametrize("hindsight", ["none", "heir", "hipss", "heir+hipss"])
def test_online_runs_end_to_end(hindsight, tmp_path, capsys):
    out = tmp_path / hindsight
    args = [
        "--online",
        "--mode",
        "default",
        "--hindsight",
        hindsight,
        *(["--hindsight-prob", "1"] if "heir" in hindsight else []),
        "--epochs",
        "2",
    ]
    assert main([*args, *ONLINE, "--workers", "1", "--out", str(out)]) == 0
    rows = metrics(out)
    assert [r["epoch"] for r in rows] == [1, 2]
    assert rows[-1]["env_steps"] == 2 * 2 * 1 * 50 and rows[-1]["updates"] == 2 * 2 * 3
    assert 0.0 <= rows[-1]["eval_success"] <= 1.0
    low, high = rows[-1]["eval_success_ci95"]
    successes = round(rows[-1]["eval_success"] * rows[-1]["eval_episodes"])
    assert (low, high) == pytest.approx(wilson_interval(successes, rows[-1]["eval_episodes"]))
    assert low <= rows[-1]["eval_success"] <= high and high - low > 0.1  # a handful of episodes: wide
    said = capsys.readouterr().out
    if hindsight.startswith("hipss") or hindsight.endswith("hipss"):
        assert "hipss_active" in rows[-1]
        # two short epochs never pass the gate, and the console says so
        assert "HIPSS never passed its gate" in said and "no transition was relabelled" in said
    else:
        assert "HIPSS" not in said


def test_online_resume_continues_the_step_count(tmp_path, capsys):
    out = tmp_path / "run"
    base = ["--online", "--mode", "default", *ONLINE, "--workers", "0"]
    assert main([*base, "--epochs", "1", "--out", str(out)]) == 0
    capsys.readouterr()
    assert main(["--resume", str(out), "--epochs", "2"]) == 0
    assert f"resuming {out} after epoch 1 of 2 (100 env steps, 6 updates)" in capsys.readouterr().out
    rows = metrics(out)
    assert [r["epoch"] for r in rows] == [1, 2]
    assert [r["env_steps"] for r in rows] == [100, 200]
    assert [r["updates"] for r in rows] == [6, 12]
    straight = tmp_path / "straight"
    assert main([*base, "--epochs", "2", "--out", str(straight)]) == 0
    assert [r["eval_success"] for r in metrics(straight)] == [r["eval_success"] for r in rows]
    assert metrics(straight)[-1]["critic_loss"] == pytest.approx(rows[-1]["critic_loss"], rel=1e-6)


def test_online_prefill_and_record(noisy_default, tmp_path):
    out, recorded = tmp_path / "run", tmp_path / "recorded"
    args = ["--online", "--mode", "default", *ONLINE, "--workers", "0", "--epochs", "1"]
    assert (
        main(
            [
                *args,
                "--replay-size",
                "20000",
                "--prefill",
                str(noisy_default),
                "--record",
                str(recorded),
                "--out",
                str(out),
            ]
        )
        == 0
    )
    dataset = LanroDataset(recorded)
    assert dataset.num_episodes == 2 and dataset.content["source"]["kind"] == "train-online"
    assert dataset.recompute_fingerprint() == dataset.fingerprint
    replay = json.loads((out / "checkpoints" / "latest" / "replay" / "episodes.json").read_text())
    assert len(replay["starts"]) == LanroDataset(noisy_default).num_episodes + 2
    # which data the run learned from is recorded, and kept when --resume --epochs rewrites the config
    prefilled = [LanroDataset(noisy_default).fingerprint]
    assert json.loads((out / "config.json").read_text())["dataset_fingerprints"] == prefilled
    assert main(["--resume", str(out), "--epochs", "2"]) == 0
    config = json.loads((out / "config.json").read_text())
    assert config["epochs"] == 2 and config["dataset_fingerprints"] == prefilled


def test_errors(noisy_default, tmp_path, capsys):
    assert main(["--offline", "--out", str(tmp_path / "x")]) == 2
    assert "--offline needs at least one --dataset" in capsys.readouterr().err
    assert main(["--resume", str(tmp_path / "nothing")]) == 1
    assert "not a run directory" in capsys.readouterr().err
    (tmp_path / "taken").mkdir()
    (tmp_path / "taken" / "keep.txt").write_text("mine")
    assert main(["--offline", "--dataset", str(noisy_default), "--out", str(tmp_path / "taken")]) == 1
    assert "already exists" in capsys.readouterr().err
    assert (tmp_path / "taken" / "keep.txt").read_text() == "mine"
    args = ["--online", "--mode", "colorshape", *ONLINE, "--workers", "0", "--epochs", "1"]
    assert main([*args, "--prefill", str(noisy_default), "--out", str(tmp_path / "y")]) == 1
    assert "does not match the run's mode" in capsys.readouterr().err
    with pytest.raises(SystemExit) as exit_info:
        main(["--online", "--hindsight", "sometimes", "--out", str(tmp_path / "z")])
    assert exit_info.value.code == 2 and "invalid choice" in capsys.readouterr().err


def test_record_survives_a_resume(tmp_path):
    out, recorded = tmp_path / "run", tmp_path / "recorded"
    base = ["--online", "--mode", "default", *ONLINE, "--workers", "0", "--record", str(recorded)]
    assert main([*base, "--epochs", "1", "--out", str(out)]) == 0
    assert LanroDataset(recorded).num_episodes == 2
    assert main(["--resume", str(out), "--epochs", "2"]) == 0
    resumed = LanroDataset(recorded)
    straight = tmp_path / "straight-recorded"
    base[-1] = str(straight)
    assert main([*base, "--epochs", "2", "--out", str(tmp_path / "straight")]) == 0
    assert resumed.num_episodes == 4
    assert resumed.fingerprint == LanroDataset(straight).fingerprint


def test_resuming_a_finished_run_does_nothing_and_repeats_its_closing_line(tmp_path, capsys):
    out, recorded = tmp_path / "run", tmp_path / "recorded"
    base = ["--online", "--mode", "default", *ONLINE, "--workers", "0", "--epochs", "1"]
    assert main([*base, "--record", str(recorded), "--out", str(out)]) == 0
    closing = capsys.readouterr().out.splitlines()[-2:]
    rows = metrics(out)
    shutil.rmtree(recorded)  # killed after the last checkpoint, before the recording was assembled
    assert main(["--resume", str(out)]) == 0
    said = capsys.readouterr().out.splitlines()
    extend = f"(--resume {out} --epochs N extends it)"
    assert said[0] == f"lanro-train: {out} has finished (epoch 1 of 1): nothing to do {extend}"
    assert said[-2:] == closing and metrics(out) == rows
    assert LanroDataset(recorded).num_episodes == 2  # the recording, assembled again


def test_the_hipss_closing_line_counts_the_labels_standing_at_the_end_not_a_sum_over_epochs():
    from lanro.train.console import hipss_state

    rows = [
        {"hipss_active": False, "hipss_meaning": 0.5, "hipss_labelled": 0},
        {"hipss_active": True, "hipss_meaning": 0.8, "hipss_labelled": 300, "hipss_contact_share": 0.9},
        {"hipss_active": True, "hipss_meaning": 0.9, "hipss_labelled": 420, "hipss_contact_share": 0.95},
    ]
    said = hipss_state(rows, 0.7)
    assert said.startswith("HIPSS active since epoch 2 (held-out meaning accuracy >= gate 0.7)")
    assert "its labels stand on 420 episodes of the replay (95% of those with a wrong-object contact)" in said
    assert "720" not in said
