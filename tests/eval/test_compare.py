"""`lanro-eval --compare`: curves of real runs grouped by method, mean and standard error over seeds."""

from PIL import Image

from lanro.eval.cli import main
from lanro.eval.compare import aggregate, group, load_curve
from lanro.train.cli import main as train


def test_compare_groups_seeds_and_writes_a_figure(noisy_default, tmp_path, capsys):
    runs = []
    for seed in (0, 1):
        out = tmp_path / f"offline-{seed}"
        args = [
            "--offline",
            "--dataset",
            str(noisy_default),
            "--steps",
            "40",
            "--eval-every",
            "20",
            "--seed",
            str(seed),
        ]
        assert (
            train([*args, "--eval-episodes", "2", "--batch-size", "64", "--threads", "1", "--out", str(out)])
            == 0
        )
        runs.append(out)
    online = tmp_path / "online"
    args = ["--online", "--mode", "default", "--epochs", "2", "--cycles", "1", "--episodes-per-worker", "1"]
    args += ["--updates-per-cycle", "2", "--batch-size", "64", "--eval-episodes", "2", "--workers", "0"]
    assert train([*args, "--out", str(online)]) == 0
    runs.append(online)
    capsys.readouterr()
    figure = tmp_path / "curves.png"
    assert main(["--compare", *map(str, runs), "--plot", str(figure)]) == 0
    table = capsys.readouterr().out
    assert "| default | offline BC 2.5 (def-noisy) | 2 |" in table
    assert "| default | LCSAC | 1 |" in table and "true env steps" in table
    assert Image.open(figure).size[0] > 500
    groups = group([load_curve(path) for path in runs])
    x, mean, error = aggregate(groups[("default", "offline BC 2.5 (def-noisy)")])
    assert x.tolist() == [20, 40] and mean.shape == error.shape == (2,)
    assert (error >= 0).all()


def test_compare_refuses_a_run_without_metrics(tmp_path, capsys):
    assert main(["--compare", str(tmp_path)]) == 1
    assert "not a run directory" in capsys.readouterr().err
