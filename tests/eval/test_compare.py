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
    assert "| default | offline BC 100 of achieving (def-noisy) | 2 |" in table
    assert "| default | LCSAC | 1 |" in table and "true env steps" in table
    assert Image.open(figure).size[0] > 500
    groups = group([load_curve(path) for path in runs])
    x, mean, low, high = aggregate(groups[("default", "offline BC 100 of achieving (def-noisy)")])
    assert x.tolist() == [20, 40] and mean.shape == low.shape == high.shape == (2,)
    assert (low <= mean).all() and (mean <= high).all()
    # a single online run: its own Wilson interval over 2 evaluation episodes is wide
    x, mean, low, high = aggregate(groups[("default", "LCSAC")])
    assert (high - low > 0.5).all()


def test_compare_refuses_a_run_without_metrics(tmp_path, capsys):
    assert main(["--compare", str(tmp_path)]) == 1
    assert "not a run directory" in capsys.readouterr().err


def curve(seed, points, method="LCSAC", name=None):
    from pathlib import Path

    import numpy as np

    from lanro.eval.compare import RunCurve

    x = np.arange(1, points + 1, dtype=np.float64) * 100
    return RunCurve(Path(name or f"run-{seed}-{points}"), method, "default", seed, x, x / x[-1], "updates")


def test_the_table_counts_distinct_seeds_shows_spread_only_for_several_and_says_when_it_cuts():
    from lanro.eval.compare import markdown_table

    table = markdown_table(group([curve(1, 3), curve(2, 3), curve(2, 5, name="long")]))
    assert "| default | LCSAC | 2 (3 runs) |" in table
    # final points 1.0, 1.0, 0.6: mean 0.87, t(2) interval 0.87 +- 4.303 * 0.231 / sqrt(3), clipped
    assert "| 0.87 (0.29-1.00) |" in table
    assert "note: default LCSAC: cut to the shortest run (3 evaluations, up to 300)" in table
    assert "long has 5 (up to 500)" in table
    single = markdown_table(group([curve(4, 2, method="HEIR")]))
    assert "| default | HEIR | 1 | 1.00 | 200 updates |" in single and "note" not in single


def test_the_t_quantiles_match_the_tables():
    from lanro.eval.compare import t_quantile_95

    assert t_quantile_95(2) == 4.303 and abs(t_quantile_95(11) - 2.201) < 2e-3
    assert abs(t_quantile_95(30) - 2.042) < 2e-3 and abs(t_quantile_95(1000) - 1.962) < 2e-3


def test_each_method_keeps_its_colour_marker_and_dash_in_every_panel_and_its_band_its_colour():
    """The figure's lines, read back: a method looks the same in every mode's panel, no two methods
    look alike, and each shaded interval is its line's colour."""
    from dataclasses import replace

    from matplotlib.colors import to_rgba

    from lanro.eval.compare import draw, pyplot

    curves = []
    for mode in ("default", "color", "colorshape"):
        methods = ("LCSAC", "HEIR", "HIPSS") if mode != "color" else ("HIPSS", "LCSAC")  # not all in each
        curves += [replace(curve(0, 3, method=m, name=f"{mode}-{m}"), mode=mode) for m in methods]
    figure = draw(group(curves))
    try:
        looks = {}
        for axis in figure.axes:
            bands = list(axis.collections)
            assert len(bands) == len(axis.lines)
            for line, band in zip(axis.lines, bands, strict=True):
                method = line.get_label().split(" (")[0]
                look = (to_rgba(line.get_color()), line.get_marker(), line.get_linestyle())
                assert looks.setdefault(method, look) == look, f"{method} changes look between panels"
                assert to_rgba(band.get_facecolor()[0])[:3] == look[0][:3], f"{method}'s band"
        assert set(looks) == {"LCSAC", "HEIR", "HIPSS"}
        assert len({look[0] for look in looks.values()}) == 3
        assert len({look[1:] for look in looks.values()}) == 3
    finally:
        pyplot().close(figure)


def test_the_caption_names_the_seeds_the_episodes_and_how_each_band_was_drawn():
    from dataclasses import replace

    import numpy as np

    from lanro.eval.compare import caption

    three = [replace(curve(s, 3), eval_episodes=(50, 50, 50)) for s in range(3)]
    single = replace(
        curve(0, 3, method="HEIR"), eval_episodes=(30, 30, 30), interval=np.zeros((3, 2), dtype=np.float64)
    )
    text = caption(group([*three, single]))
    assert text.startswith("1-3 seeds per curve; 30-50 evaluation episodes per point;")
    assert "Student's t over seeds" in text and "Wilson over a single run's episodes" in text
    assert caption(group([single])) == (
        "1 seed per curve; 30 evaluation episodes per point; bands: 95 % interval (Wilson over a single "
        "run's episodes)"
    )
    assert "evaluation episodes not recorded" in caption(group([curve(0, 2)]))


def test_axis_ticks_read_in_thousands_and_millions():
    from lanro.eval.compare import step_label

    assert [step_label(v) for v in (0, 500, 2_000, 200_000, 1_000_000, 1_500_000)] == [
        "0",
        "500",
        "2 k",
        "200 k",
        "1 M",
        "1.5 M",
    ]
