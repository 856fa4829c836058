"""`lanro-eval --hipss` on real datasets: report contents, JSON summary, errors."""

import json

from lanro.eval.cli import main


def test_report_on_the_training_dataset(default_hipss_model, noisy_default, tmp_path, capsys):
    assert (
        main(["--hipss", str(default_hipss_model), "--dataset", str(noisy_default), "--out", str(tmp_path)])
        == 0
    )
    table = capsys.readouterr().out
    assert "successful episodes" in table and "wrong-object contacts vs expert" in table
    assert "trained on this dataset" in table
    report = json.loads((tmp_path / "summary.json").read_text())
    contacts = report["contacts"]["metrics"]
    assert contacts["count"] > 40 and 0.0 <= contacts["meaning"] <= 1.0
    assert contacts["meaning"] > 0.6, "the fixture model is well above chance (1/3)"
    colour = report["contacts"]["confusion"]["colour"]
    assert set(colour) <= {"red", "green", "blue"}
    assert sum(sum(row.values()) for row in colour.values()) == contacts["count"]
    assert report["successes"]["metrics"]["valid"] == 1.0


def test_json_on_another_dataset_of_another_mode_is_refused(default_hipss_model, mixed_colorshape, capsys):
    assert main(["--hipss", str(default_hipss_model), "--dataset", str(mixed_colorshape)]) == 1
    assert "vocabulary" in capsys.readouterr().err


def test_missing_model(noisy_default, tmp_path, capsys):
    assert main(["--hipss", str(tmp_path), "--dataset", str(noisy_default)]) == 1
    assert "not a HIPSS model directory" in capsys.readouterr().err
