"""`lanro-demo`: the expert roll-out, the smoke run of every stage (--quick), and the full demo (slow)."""

import json

import pytest

from lanro.demo import main


def test_expert_demo(capsys):
    assert main(["--expert", "--episodes", "1", "--mode", "default"]) == 0
    assert "expert success at the final step" in capsys.readouterr().out


def test_options_of_the_other_kind_of_run_are_refused(capsys):
    assert main(["--mode", "color"]) == 2
    assert "--mode does not apply without --expert" in capsys.readouterr().err
    assert main(["--expert", "--quick"]) == 2
    assert "--quick does not apply to --expert" in capsys.readouterr().err


def test_demo_refuses_a_foreign_directory(tmp_path, capsys):
    (tmp_path / "mine.txt").write_text("keep")
    assert main(["--out", str(tmp_path)]) == 1
    assert "already exists: choose another --out or pass --overwrite" in capsys.readouterr().err
    assert main(["--out", str(tmp_path), "--overwrite"]) == 1
    assert "is not a demo (no .lanro-demo)" in capsys.readouterr().err
    assert (tmp_path / "mine.txt").read_text() == "keep"


def test_quick_demo_runs_every_stage_and_ends_with_a_verdict(tmp_path, capsys, hf_offline):
    out = tmp_path / "demo"
    assert main(["--quick", "--out", str(out)]) == 0
    printed = capsys.readouterr().out
    for name in ("def-raw", "def-model", "def-heir", "def-hipss"):
        assert (out / "data" / name / "meta" / "lanro.json").is_file()
    for name in ("def-raw", "def-heir", "def-hipss"):
        assert (out / "runs" / name / "checkpoints" / "best").is_dir()
        assert json.loads((out / "evals" / name / "summary.json").read_text())["episodes"] == 20
    assert (out / "runs" / "online-heir" / "metrics.jsonl").is_file()
    assert (out / "evals" / "curves.png").is_file() and (out / "evals" / "verdict.png").is_file()
    record = json.loads((out / "evals" / "verdict.json").read_text())
    assert list(record["arms"]) == ["random", "raw", "HEIR", "HIPSS"] and record["seed"] == 0
    assert set(record["against_raw"]) == {"HEIR", "HIPSS"}
    verdict = printed[printed.index("== verdict") :]
    assert "measured on 20 episodes it was neither trained nor chosen on" in verdict
    for label in ("random", "raw", "HEIR", "HIPSS"):
        assert f"\n  {label} " in verdict
    assert "--quick is a smoke run" in verdict and "next:" in verdict


def test_a_rerun_replaces_only_the_demos_own_output(tmp_path, capsys):
    from lanro.demo.pipeline import fresh_directory

    out = tmp_path / "demo"
    fresh_directory(out, overwrite=False)
    (out / "data").mkdir()
    (out / "data" / "old.txt").write_text("an earlier demo's")
    assert main(["--out", str(out), "--seed", "1"]) == 1  # an earlier demo: only with --overwrite
    assert f"{out} already exists" in capsys.readouterr().err
    fresh_directory(out, overwrite=True)
    assert not (out / "data").exists() and (out / ".lanro-demo").is_file()
    (out / "notes.md").write_text("mine")  # a file of the user's inside: never deleted
    assert main(["--out", str(out), "--overwrite"]) == 1
    assert "holds files the toolkit did not write (notes.md)" in capsys.readouterr().err
    assert (out / "notes.md").read_text() == "mine"


@pytest.mark.slow
def test_the_demo_shows_relabelling_beat_the_raw_data(tmp_path, capsys, hf_offline):
    out = tmp_path / "demo"
    assert main(["--out", str(out)]) == 0
    verdict = " ".join(capsys.readouterr().out.split("== verdict")[1].split())  # the sentences unwrapped
    assert "Trained on HEIR's relabelled data, the policy beats the one trained on the raw data" in verdict
    assert "Trained on HIPSS's relabelled data, the policy beats the one trained on the raw data" in verdict
    assert (out / "evals" / "verdict.png").is_file()


@pytest.mark.slow  # a second pipeline run of 12 s beside the quick demo; the default suite near its budget
def test_a_hipss_model_below_its_gate_is_left_out_and_the_verdict_says_the_rest(tmp_path, capsys, hf_offline):
    from dataclasses import replace

    from lanro.demo.pipeline import QUICK, run_pipeline

    # HIPSS learns from 12 episodes here: far too few to pass its gate, and no --force outside --quick;
    # the rest of the budget is as small as a verdict allows
    small = {"episodes": 24, "updates": 20, "batch_size": 64, "eval_every": 20, "eval_episodes": 2}
    budget = replace(QUICK, model_episodes=12, final_episodes=6, smoke=False, **small)
    arms = run_pipeline(tmp_path / "demo", budget, seed=0, workers=1)
    printed = capsys.readouterr().out
    assert [arm.label for arm in arms] == ["raw", "HEIR"]
    assert "HIPSS is left out of the comparison: its model missed the gate" in printed
    assert not (tmp_path / "demo" / "runs" / "def-hipss").exists()
    assert "\n  HIPSS " not in printed.split("== verdict")[1]
    assert not (tmp_path / "demo" / "runs" / "online-heir").exists()  # online training only with --quick
