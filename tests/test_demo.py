"""`lanro-demo`: the expert roll-out (fast) and the whole pipeline (slow)."""

import json

import pytest

from lanro.demo import main


def test_expert_demo(capsys):
    assert main(["--expert", "--episodes", "1", "--mode", "default"]) == 0
    assert "expert success at the final step" in capsys.readouterr().out


def test_demo_refuses_a_foreign_directory(tmp_path):
    (tmp_path / "mine.txt").write_text("keep")
    with pytest.raises(SystemExit, match="was not made by lanro-demo"):
        main(["--out", str(tmp_path)])
    assert (tmp_path / "mine.txt").read_text() == "keep"


@pytest.mark.slow
def test_pipeline_demo(tmp_path, capsys, hf_offline):
    out = tmp_path / "demo"
    assert main(["--out", str(out), "--pipeline-episodes", "300"]) == 0
    printed = capsys.readouterr().out
    assert "artefacts" in printed
    for name in ("def-noisy", "def-heir", "def-hipss"):
        assert (out / "data" / name / "meta" / "lanro.json").is_file()
        assert (out / "runs" / f"offline-{name}" / "metrics.jsonl").is_file()
    summary = json.loads((out / "evals" / "offline-def-hipss" / "summary.json").read_text())
    assert summary["episodes"] == 20
    assert (out / "evals" / "curves.png").is_file()
