"""The demo's verdict: what it says follows from the intervals, and its figure draws every arm."""

import json

from lanro.demo.verdict import Arm, arm_from_summary, gain_sentence, verdict

RAW = Arm("raw", "the raw data", 24, 200)
CHANCE = Arm("random", "uniform random actions", 0, 200)


def test_a_gain_larger_than_its_interval_is_called_so():
    heir = Arm("HEIR", "HEIR's relabelled data", 74, 200)  # 0.37 against 0.12
    sentence = gain_sentence(heir, RAW)
    assert sentence.startswith(
        "Trained on HEIR's relabelled data, the policy beats the one trained on the raw data"
    )
    assert "by 0.25 (95 % interval +0.17 to +0.33)" in sentence and "not evaluation noise" in sentence


def test_a_difference_within_its_interval_is_not_called_a_gain():
    close = Arm("HIPSS", "HIPSS's relabelled data", 30, 200)  # 0.15 against 0.12
    sentence = gain_sentence(close, RAW)
    assert "are not told apart here (+0.03" in sentence and "which holds zero" in sentence
    assert "falls below" in gain_sentence(Arm("worse", "other data", 2, 200), RAW)


def test_the_verdict_tables_every_arm_and_judges_learning_against_chance():
    heir = Arm("HEIR", "HEIR's relabelled data", 74, 200)
    lines = verdict([heir], RAW, CHANCE)
    assert lines[0].split() == ["random", "0.00", "(0.00-0.02)"]
    assert lines[1].split() == ["raw", "0.12", "(0.08-0.17)"]
    assert lines[2].split()[:6] == ["HEIR", "0.37", "(0.31-0.44)", "+0.25", "against", "raw"]
    assert "The policy trained on HEIR's relabelled data learned: 0.37 against 0.00" in lines[4]
    nothing = verdict(
        [Arm("HEIR", "HEIR's data", 1, 20)], Arm("raw", "the raw data", 0, 20), Arm("random", "r", 0, 20)
    )
    assert "No policy is clearly above r (0.00) here." in nothing


def test_an_arm_reads_the_evaluation_summary(tmp_path):
    summary = tmp_path / "summary.json"
    summary.write_text(json.dumps({"episodes": 200, "success_rate": 0.37, "mean_return": -30.0}))
    assert arm_from_summary("HEIR", "HEIR's data", summary) == Arm("HEIR", "HEIR's data", 74, 200)


def test_the_verdict_figure_has_a_row_and_an_interval_per_arm(tmp_path):

    from lanro.demo.figure import draw_verdict, plot_verdict
    from lanro.eval.compare import pyplot

    arms = [CHANCE, RAW, Arm("HEIR", "h", 74, 200)]
    figure = draw_verdict(arms, 0)
    try:
        (axis,) = figure.axes
        rows = dict(
            zip(axis.get_yticks(), (label.get_text() for label in axis.get_yticklabels()), strict=True)
        )
        assert [rows[y] for y in sorted(rows, reverse=True)] == ["random", "raw", "HEIR"]  # the first on top
        markers = [line for line in axis.lines if line.get_marker() == "o"]
        assert sorted(float(line.get_xdata()[0]) for line in markers) == [0.0, 0.12, 0.37]
        bars = [segment for collection in axis.collections for segment in collection.get_segments()]
        spans = sorted((round(float(s[0][0]), 2), round(float(s[1][0]), 2)) for s in bars)
        assert spans == [(0.0, 0.02), (0.08, 0.17), (0.31, 0.44)]  # each arm's Wilson interval
        assert "200 fresh episodes (lanro-demo --seed 0)" in axis.get_title()
    finally:
        pyplot().close(figure)
    assert plot_verdict(arms, 0, tmp_path / "v.png").stat().st_size > 0
    assert not list(tmp_path.glob(".*tmp*"))


def test_the_meaning_names_the_arms_whose_gain_holds_and_what_one_seed_leaves_open():
    from lanro.demo.verdict import meaning

    heir, close = Arm("HEIR", "h", 74, 200), Arm("HIPSS", "p", 30, 200)
    text = meaning([heir, close], RAW, 0.9, 200)
    assert "90% of the episodes touch the wrong object" in text and "(HEIR) succeed far more often" in text
    assert "one training seed" in text and "--seed 1" in text
    assert "not told apart" in meaning([close], RAW, 0.9, 200)


def test_the_verdict_record_holds_every_arm_and_each_gain_with_its_interval():
    from lanro.demo.verdict import verdict_record

    record = verdict_record([Arm("HEIR", "h", 74, 200)], RAW, CHANCE, 3)
    assert record["seed"] == 3 and record["arms"]["raw"]["successes"] == 24
    gain = record["against_raw"]["HEIR"]
    assert abs(gain["difference"] - 0.25) < 1e-9 and gain["holds"] and 0.16 < gain["ci95"][0] < 0.18
