"""`lanro-eval --policy` on a policy trained by `lanro-train` on real data."""

import json

import pytest

from lanro.eval.cli import main
from lanro.runtime.evaluation import difference_interval, wilson_interval
from lanro.train.cli import main as train


@pytest.fixture(scope="module")
def trained_run(noisy_default, tmp_path_factory):
    out = tmp_path_factory.mktemp("runs") / "offline"
    args = ["--offline", "--dataset", str(noisy_default), "--steps", "40", "--eval-every", "40"]
    assert (
        train([*args, "--eval-episodes", "2", "--batch-size", "128", "--threads", "1", "--out", str(out)])
        == 0
    )
    return out


def test_report_and_summary(trained_run, tmp_path, capsys):
    first = tmp_path / "first"
    assert main(["--policy", str(trained_run), "--episodes", "6", "--out", str(first)]) == 0
    table = capsys.readouterr().out
    assert "success at the last step" in table and "per colour" in table
    report = json.loads((first / "summary.json").read_text())
    assert report["episodes"] == 6 and report["mode"] == "default"
    low, high = report["success_ci95"]
    assert 0.0 <= low <= report["success_rate"] <= high <= 1.0
    assert sum(row["episodes"] for row in report["per_instruction"].values()) == 6
    assert set(report["per_colour"]) <= {"red", "green", "blue"}
    again = tmp_path / "again"
    assert main(["--policy", str(trained_run), "--episodes", "6", "--out", str(again)]) == 0
    assert json.loads((again / "summary.json").read_text())["per_instruction"] == report["per_instruction"]


def test_worker_processes_give_the_same_report(trained_run, tmp_path):
    common = ["--policy", str(trained_run), "--episodes", "6", "--json"]
    assert main([*common, "--out", str(tmp_path / "one")]) == 0
    assert main([*common, "--workers", "2", "--out", str(tmp_path / "two")]) == 0
    one = json.loads((tmp_path / "one" / "summary.json").read_text())
    assert json.loads((tmp_path / "two" / "summary.json").read_text()) == one


def test_a_mode_the_policy_cannot_read_is_refused(trained_run, capsys):
    assert main(["--policy", str(trained_run), "--mode", "colorshape", "--episodes", "2"]) == 1
    assert "use the trained mode" in capsys.readouterr().err


def test_missing_checkpoint(tmp_path, capsys):
    assert main(["--policy", str(tmp_path), "--episodes", "2"]) == 1
    assert "not an LCSAC checkpoint" in capsys.readouterr().err


def test_wilson_interval():
    assert wilson_interval(0, 0) == (0.0, 1.0)
    low, high = wilson_interval(80, 100)
    assert 0.70 < low < 0.72 and 0.86 < high < 0.88
    assert wilson_interval(10, 10)[1] == pytest.approx(1.0) and wilson_interval(0, 10)[0] == pytest.approx(
        0.0
    )


def test_difference_interval_matches_newcombes_worked_example():
    # Newcombe (1998), Statistics in Medicine 17, example (a): 56/70 against 48/80, method 10
    low, high = difference_interval(56, 70, 48, 80)
    assert low == pytest.approx(0.0524, abs=1e-4) and high == pytest.approx(0.3339, abs=1e-4)
    low, high = difference_interval(48, 80, 56, 70)  # the other way round: the mirror image
    assert low == pytest.approx(-0.3339, abs=1e-4) and high == pytest.approx(-0.0524, abs=1e-4)
    assert difference_interval(0, 0, 5, 10) == (-1.0, 1.0)
    low, high = difference_interval(10, 10, 0, 10)  # at the bounds it stays inside [-1, 1]
    assert 0.5 < low < high <= 1.0


def test_videos_are_playable_mp4_with_every_step(trained_run, tmp_path):
    import av

    assert (
        main(["--policy", str(trained_run), "--episodes", "1", "--video", "1", "--out", str(tmp_path)]) == 0
    )
    report = json.loads((tmp_path / "summary.json").read_text())
    (video,) = report["videos"]
    with av.open(video) as container:
        frames = [frame.to_ndarray(format="rgb24") for frame in container.decode(video=0)]
    assert len(frames) == 51  # 50 steps and the final state
    assert frames[0].shape == (240, 320, 3) and frames[0][:10].mean() < 60  # the caption band is dark


def test_collect_with_a_trained_policy(trained_run, tmp_path):
    from lanro.agent.checkpoint import load_agent
    from lanro.collect.cli import main as collect
    from lanro.datasets.reader import LanroDataset
    from lanro.runtime.run_dir import RunDirectory

    args = [
        "--mode",
        "default",
        "--episodes",
        "3",
        "--policy",
        "checkpoint",
        "--checkpoint",
        str(trained_run),
    ]
    assert collect([*args, "--out", str(tmp_path / "a")]) == 0
    assert collect([*args, "--workers", "2", "--out", str(tmp_path / "b")]) == 0
    a, b = LanroDataset(tmp_path / "a"), LanroDataset(tmp_path / "b")
    assert a.fingerprint == b.fingerprint and a.num_episodes == 3
    fingerprint = load_agent(RunDirectory(trained_run).agent_path)[1]["fingerprint"]
    assert a.content["source"]["policy"] == "checkpoint"
    assert a.content["source"]["policy_kwargs"] == {"checkpoint_fingerprint": fingerprint}
    assert (
        collect(
            ["--mode", "default", "--episodes", "1", "--policy", "checkpoint", "--out", str(tmp_path / "c")]
        )
        == 2
    )
