"""The training commands the experiment scripts under ``experiments/`` build are ones ``lanro-train``
accepts: every option parses and applies, so a grid cell never fails on its command line hours in."""

import json
import shutil
import sys
from pathlib import Path

import pytest

from lanro.commands import given_options
from lanro.datasets.reader import LanroDataset
from lanro.hipss.checkpoint import load_checkpoint
from lanro.train.arguments import build_parser, check_options
from lanro.train.run_settings import new_config

sys.path.insert(0, str(Path(__file__).resolve().parents[1] / "experiments"))
import grid_cells
import grid_offline
import grid_tables
import online_ablations
import paper_experiment


def accepted(argv: list[str]):
    """The resolved config of ``lanro-train argv``; fails the test where lanro-train would refuse."""
    parser = build_parser()
    args = parser.parse_args(argv)
    check_options(args, given_options(parser, argv))
    config, _, _, _ = new_config(args)
    return config


@pytest.mark.parametrize("preset", [[], ["--preset", "small"], ["--preset", "quarter"]])
@pytest.mark.parametrize("method", list(grid_cells.METHODS))
def test_every_paper_experiment_cell_is_a_valid_command(preset, method):
    args = paper_experiment.parse_args(preset)
    for mode in grid_cells.MODES:
        config = accepted(paper_experiment.online_cell(args, mode, method, seed=1))
        assert config.hindsight == grid_cells.METHODS[method] and config.seed == 1
        if preset == ["--preset", "quarter"]:
            per_epoch = config.cycles * config.workers * config.episodes_per_worker * 50
            assert config.epochs * per_epoch == paper_experiment.QUARTER_BUDGETS[mode]
            assert config.updates_per_cycle == 120 and config.eval_episodes == 50


@pytest.mark.parametrize("hindsight", ["none", "heir", "hipss"])
@pytest.mark.parametrize("variant", list(online_ablations.VARIANTS))
def test_every_ablation_variant_is_a_valid_command(variant, hindsight):
    if hindsight == "none" and any(
        "relabel" in o or o in ("--k", "--strategy") for o in online_ablations.VARIANTS[variant]
    ):
        pytest.skip("a relabelling variant, run with hindsight only")
    accepted(online_ablations.ablation_cell("default", hindsight, variant, 0, 2, 10))


@pytest.mark.parametrize("preset", [[], ["--preset", "small"], ["--preset", "quarter"]])
def test_every_offline_cell_is_a_valid_command_and_records_its_mode(preset, noisy_default):
    args = paper_experiment.parse_args(preset)
    config = accepted(grid_offline.offline_cell(args, noisy_default, seed=2, relabelled=True))
    assert config.seed == 2 and config.steps == args.offline_steps and config.mode == "default"
    assert config.steps // config.eval_every == 3  # three evaluations, the last at the end
    assert config.relabel_ratio == (0.25 if preset == ["--preset", "quarter"] else None)
    raw = accepted(grid_offline.offline_cell(args, noisy_default, seed=2, relabelled=False))
    assert raw.relabel_ratio is None  # a raw dataset has no relabelled transitions to draw


def test_the_quarter_preset_studies_two_dataset_sizes_of_a_policy_often_at_the_wrong_object():
    args = paper_experiment.parse_args(["--preset", "quarter"])
    assert args.episodes == [250, 1000] and args.wrong_object_prob == 0.5 and args.offline_steps == 3000
    assert args.relabel_reward == "held" and paper_experiment.parse_args([]).relabel_reward == "signal"
    explicit = paper_experiment.parse_args(["--preset", "quarter", "--relabel-reward", "signal"])
    assert explicit.relabel_reward == "signal"
    assert paper_experiment.parse_args(["--preset", "quarter", "--episodes", "80"]).episodes == [80]


@pytest.mark.parametrize("preset", ["small", "quarter"])
def test_an_option_typed_with_its_default_value_is_not_replaced_by_the_preset(preset):
    """``--preset quarter --episodes 2000`` studies 2,000 episodes, though 2,000 is also the default."""
    parser_defaults = paper_experiment.parse_args([])
    values = paper_experiment.SMALL if preset == "small" else paper_experiment.QUARTER
    for name, value in values.items():
        default = getattr(parser_defaults, name)
        if default == value or default is None:
            continue
        typed = default if isinstance(default, list) else [default]
        flag = "--" + name.replace("_", "-")
        args = paper_experiment.parse_args(["--preset", preset, flag, *map(str, typed)])
        assert getattr(args, name) == default, name
        assert getattr(paper_experiment.parse_args(["--preset", preset]), name) == value, name


def kept_offline_run(folder: Path, name: str, successes: list[float]) -> None:
    """A kept offline cell as paper_experiment writes it: its config and one metrics row per evaluation."""
    run = folder / name
    run.mkdir(parents=True)
    (run / "config.json").write_text('{"trainer": "offline", "mode": "default"}')
    rows = [f'{{"updates": {1000 * (i + 1)}, "eval_success": {s}}}' for i, s in enumerate(successes)]
    (run / "metrics.jsonl").write_text("\n".join(rows) + "\n")


def test_offline_gains_pair_the_seeds_and_give_a_t_interval(tmp_path):
    for seed, (raw, heir) in enumerate([(0.5, 0.7), (0.6, 0.7), (0.4, 0.7)]):
        kept_offline_run(tmp_path, f"default-250-raw-{seed}", [0.0, raw])
        kept_offline_run(tmp_path, f"default-250-heir-{seed}", [0.1, heir])
    kept_offline_run(tmp_path, "colorshape-1000-raw-0", [0.2])
    table = grid_tables.offline_gains(tmp_path).splitlines()
    assert table[0].startswith("| mode | episodes | seeds | raw | HEIR | HIPSS | HEIR - raw")
    default, colorshape = table[2], table[3]
    # raw 0.5 +- 4.303 * 0.1 / sqrt(3); HEIR constant 0.7; the paired gain 0.2 with the raw spread
    assert default == (
        "| default | 250 | 3 | 0.50 (0.25 to 0.75) | 0.70 (0.70 to 0.70) | - | 0.20 (-0.05 to 0.45) | - |"
    )
    assert colorshape == "| colorshape | 1,000 | 1 | 0.20 | - | - | - | - |"


def test_a_variant_of_the_offline_study_is_compared_cell_by_cell_with_another(tmp_path):
    held, signal = tmp_path / "held" / "offline", tmp_path / "signal" / "offline"
    for seed, (a, b) in enumerate([(0.6, 0.3), (0.7, 0.3), (0.5, 0.3)]):
        kept_offline_run(held, f"default-1000-heir-{seed}", [0.1, a])
        kept_offline_run(signal, f"default-1000-heir-{seed}", [0.2, b])
        kept_offline_run(held, f"default-1000-raw-{seed}", [0.4])  # the same raw cells: no difference
        kept_offline_run(signal, f"default-1000-raw-{seed}", [0.4])
    kept_offline_run(held, "default-1000-hipss-0", [0.5])  # no counterpart in the baseline: left out
    table = grid_tables.offline_against(held, signal).splitlines()
    assert table[2:] == [
        "| default | 1,000 | HEIR | 3 | 0.60 (0.35 to 0.85) | 0.30 (0.30 to 0.30) | 0.30 (0.05 to 0.55) |",
        "| default | 1,000 | raw | 3 | 0.40 (0.40 to 0.40) | 0.40 (0.40 to 0.40) | 0.00 (0.00 to 0.00) |",
    ]


def test_a_cell_kept_in_the_repository_is_reused_only_when_finished_with_the_same_settings(tmp_path):
    kept_offline_run(tmp_path, "default-250-raw-0", [0.1, 0.2, 0.3])
    (tmp_path / "default-250-raw-0" / "config.json").write_text('{"mode": "default", "seed": 0}')
    kept = tmp_path / "default-250-raw-0"
    assert grid_cells.kept_finished(kept, 3000, "updates", {"mode": "default", "seed": 0})
    assert not grid_cells.kept_finished(kept, 4000, "updates", {"mode": "default", "seed": 0})
    assert not grid_cells.kept_finished(kept, 3000, "updates", {"mode": "default", "seed": 1})
    assert not grid_cells.kept_finished(tmp_path / "missing", 1, "updates", {})
    (kept / "config.json").write_text('{"seed": 0, "datasets": ["/scratch/default-250-heir"]}')
    assert grid_cells.kept_finished(kept, 3000, "updates", {"seed": 0, "dataset": "default-250-heir"})
    assert not grid_cells.kept_finished(kept, 3000, "updates", {"dataset": "default-250-heir-k16"})
    (kept / "config.json").write_text('{"seed": 0, "sac": {"bc_normalise": false}}')
    assert grid_cells.kept_finished(kept, 3000, "updates", {"sac.bc_normalise": False})
    assert not grid_cells.kept_finished(kept, 3000, "updates", {"sac.bc_normalise": True})


def test_offline_cells_pass_bc_normalise_on():
    args = paper_experiment.parse_args(["--preset", "quarter", "--bc-normalise"])
    assert "--bc-normalise" in grid_offline.offline_cell(args, Path("d"), 0, relabelled=False)
    plain = paper_experiment.parse_args(["--preset", "quarter"])
    assert "--bc-normalise" not in grid_offline.offline_cell(plain, Path("d"), 0, relabelled=True)
    td3_bc = paper_experiment.parse_args(["--bc-normalise", "--bc-weight", "0.4"])
    assert grid_offline.offline_cell(td3_bc, Path("d"), 0, relabelled=False)[-5:] == [
        "--bc-normalise",
        "--bc-on",
        "all",
        "--bc-weight",
        "0.4",
    ]


def test_datasets_relabelled_with_another_strategy_and_cells_cloning_achieving_ones_are_told_apart():
    args = ["--preset", "quarter", "--wrong-object-prob", "0.9", "--strategy", "final", "--k", "50"]
    approach = paper_experiment.parse_args([*args, "--bc-on", "achieving"])
    name = grid_offline.offline_dataset_name
    assert name(approach, "default", 1000, "heir") == "default-1000-heir-w0.9-final-k50-held"
    assert name(approach, "default", 1000, "raw") == "default-1000-raw-w0.9"  # not relabelled: shared
    cell = grid_offline.offline_cell(approach, Path("d"), 0, relabelled=True)
    assert cell[cell.index("--bc-on") + 1] == "achieving"
    resolved = grid_cells.resolved_offline_config(cell, "default")
    assert resolved["bc_on"] == "achieving"
    plain = paper_experiment.parse_args(args[:4])
    plain_cell = grid_offline.offline_cell(plain, Path("d"), 0, relabelled=True)
    assert plain_cell[plain_cell.index("--bc-on") + 1] == "all"  # the study's, given: not lanro-train's
    assert (
        grid_cells.resolved_offline_config(
            grid_offline.offline_cell(plain, Path("d"), 0, relabelled=True), "default"
        )["bc_on"]
        == "all"
    )


def test_relabelled_datasets_are_named_by_their_k_and_reward_rule():
    args = paper_experiment.parse_args(["--preset", "quarter", "--k", "16", "--relabel-reward", "signal"])
    assert grid_offline.offline_dataset_name(args, "shape", 250, "heir") == "shape-250-heir-k16"
    assert grid_offline.offline_dataset_name(args, "shape", 250, "raw") == "shape-250-raw"
    default = paper_experiment.parse_args([])
    assert grid_offline.offline_dataset_name(default, "shape", 250, "hipss") == "shape-250-hipss"
    held = paper_experiment.parse_args(["--relabel-reward", "held", "--k", "16"])
    name = grid_offline.offline_dataset_name
    assert name(held, "default", 1000, "heir") == "default-1000-heir-k16-held"
    assert name(held, "default", 1000, "raw") == "default-1000-raw"


def test_datasets_of_another_wrong_object_share_are_named_apart():
    name = grid_offline.offline_dataset_name
    mostly_wrong = paper_experiment.parse_args(["--preset", "quarter", "--wrong-object-prob", "0.9"])
    assert name(mostly_wrong, "default", 1000, "raw") == "default-1000-raw-w0.9"
    assert name(mostly_wrong, "default", 1000, "hipss") == "default-1000-hipss-w0.9-held"
    assert (
        name(paper_experiment.parse_args(["--preset", "quarter"]), "default", 1000, "raw")
        == "default-1000-raw"
    )


def test_a_hipss_dataset_relabelled_with_another_shares_model_is_named_by_it():
    name = grid_offline.offline_dataset_name
    args = ["--preset", "quarter", "--wrong-object-prob", "0.9", "--hipss-model-share", "0.5"]
    borrowing = paper_experiment.parse_args(args)
    assert name(borrowing, "shape", 1000, "hipss") == "shape-1000-hipss-w0.9-held-model0.5"
    assert name(borrowing, "shape", 1000, "heir") == "shape-1000-heir-w0.9-held"  # HEIR has no model
    own = paper_experiment.parse_args(["--preset", "quarter", "--hipss-model-share", "0.5"])
    assert name(own, "shape", 1000, "hipss") == "shape-1000-hipss-held"  # the study's own model


def test_the_grid_relabels_a_few_successes_dataset_with_the_model_of_another_share(
    noisy_default, default_hipss_model, tmp_path
):
    """The HIPSS dataset of a study at one wrong-object share is relabelled by the model the grid
    trained on (and keeps under the name of) the dataset of the share given by --hipss-model-share,
    without training one on the studied dataset; the dataset's provenance names that model."""
    args = paper_experiment.parse_args(
        [
            "--preset",
            "quarter",
            "--wrong-object-prob",
            "0.9",
            "--hipss-model-share",
            "0.5",
            "--out",
            str(tmp_path),
        ]
    )
    episodes = LanroDataset(noisy_default).num_episodes
    (tmp_path / "data").mkdir()
    studied = tmp_path / "data" / grid_offline.offline_dataset_name(args, "default", episodes, "raw")
    shutil.copytree(noisy_default, studied)  # the dataset of the study, as if collected at 0.9
    lender = tmp_path / "models" / f"hipss-default-{episodes}-raw"  # the model of the 0.5 dataset
    shutil.copytree(default_hipss_model, lender)
    found = grid_offline.offline_datasets(args, "default", episodes, {"hipss"})
    assert found["raw"] == studied
    assert found["hipss"].name == f"default-{episodes}-hipss-w0.9-held-model0.5"
    relabelled = LanroDataset(found["hipss"])
    assert relabelled.content["source"]["model"]["fingerprint"] == load_checkpoint(lender).fingerprint
    assert relabelled.num_episodes > LanroDataset(studied).num_episodes
    assert sorted(p.name for p in (tmp_path / "models").iterdir()) == [lender.name]  # none trained
    assert sorted(p.name for p in (tmp_path / "data").iterdir()) == sorted(
        [studied.name, found["hipss"].name]
    )
    written = {f: f.stat().st_mtime_ns for f in found["hipss"].rglob("*")}
    again = grid_offline.offline_datasets(args, "default", episodes, {"hipss"})
    assert again["hipss"] == found["hipss"]
    assert {f: f.stat().st_mtime_ns for f in found["hipss"].rglob("*")} == written  # kept, not rewritten


def test_a_kept_offline_cell_is_reused_only_by_a_study_of_its_own_length():
    """A cell kept with 3,000 updates is not passed off (nor resumed) as one of a longer study."""
    kept_cell = paper_experiment.RESULTS / "quarter" / "offline-w0.9" / "offline" / "default-1000-raw-0"
    study = ["--preset", "quarter", "--wrong-object-prob", "0.9"]
    same = paper_experiment.parse_args(study)
    longer = paper_experiment.parse_args([*study, "--offline-steps", "15000"])
    assert grid_cells.same_settings(kept_cell, grid_offline.offline_settings(same, "default", 1000, "raw", 0))
    assert not grid_cells.same_settings(
        kept_cell, grid_offline.offline_settings(longer, "default", 1000, "raw", 0)
    )
    assert not grid_cells.same_settings(
        kept_cell, grid_offline.offline_settings(same, "default", 1000, "raw", 1)
    )


def test_a_scratch_cell_of_another_variant_is_started_over_not_passed_off_as_it(noisy_default, tmp_path):
    out = tmp_path / "default-240-raw-0"
    cell = ["--offline", "--dataset", str(noisy_default), "--steps", "4", "--eval-every", "4"]
    cell += ["--eval-episodes", "1", "--seed", "0"]
    plain = {"seed": 0, "sac.bc_normalise": False}
    assert grid_cells.run_cell(out, cell, 4, "updates", plain) == "ran"
    assert grid_cells.run_cell(out, cell, 4, "updates", plain) == "done before"
    normalised = {"seed": 0, "sac.bc_normalise": True}
    assert grid_cells.run_cell(out, [*cell, "--bc-normalise"], 4, "updates", normalised) == "ran"
    assert json.loads((out / "config.json").read_text())["sac"]["bc_normalise"] is True


def test_each_offline_cell_of_the_grid_is_resumed_under_its_own_settings(noisy_default, tmp_path, capsys):
    """A scratch cell the grid finished (or was interrupted in) is picked up again under that cell's
    own settings: it was checked against the last cell's (another dataset or seed), so an interrupted
    cell of seed 0 in a study of seeds 0 and 1 was started over from its first update."""
    episodes = LanroDataset(noisy_default).num_episodes
    argv = ["--skip-online", "--modes", "default", "--methods", "lcsac", "--seeds", "0", "1"]
    argv += ["--episodes", str(episodes), "--offline-steps", "3", "--eval-episodes", "1"]
    args = paper_experiment.parse_args(
        [*argv, "--out", str(tmp_path / "out"), "--results", str(tmp_path / "kept")]
    )
    shutil.copytree(
        noisy_default,
        args.out / "data" / grid_offline.offline_dataset_name(args, "default", episodes, "raw"),
    )
    grid_offline.offline_grid(args)
    first = capsys.readouterr().out
    assert first.count(": ran (") == 2, first
    shutil.rmtree(args.results / "offline" / f"default-{episodes}-raw-0")  # as if its copy was lost
    grid_offline.offline_grid(args)
    again = capsys.readouterr().out
    assert "raw    seed 0: done before" in again and again.count("kept in") == 1, again


def test_offline_cells_evaluate_their_last_and_best_policies_on_fresh_episodes(
    noisy_default, tmp_path, capsys
):
    """--offline-final-episodes: each cell's last policy and its best evaluation's policy measured on
    the same fresh episodes, kept beside its metrics; a kept cell without them is evaluated, not rerun."""
    episodes = LanroDataset(noisy_default).num_episodes
    argv = ["--skip-online", "--modes", "default", "--methods", "lcsac", "--seeds", "0"]
    argv += ["--episodes", str(episodes), "--offline-steps", "6", "--eval-episodes", "3"]
    args = paper_experiment.parse_args(
        [*argv, "--out", str(tmp_path / "out"), "--results", str(tmp_path / "kept")]
    )
    name = grid_offline.offline_dataset_name(args, "default", episodes, "raw")
    shutil.copytree(noisy_default, args.out / "data" / name)
    grid_offline.offline_grid(args)
    kept = args.results / "offline" / f"default-{episodes}-raw-0"
    assert not list(kept.glob("eval-*.json"))  # not asked for
    args.offline_final_episodes = 4
    grid_offline.offline_grid(args)
    assert ": done before" in capsys.readouterr().out  # evaluated, not trained again
    last = json.loads((kept / "eval-final-4.json").read_text())
    best = json.loads((kept / "eval-best-4.json").read_text())
    assert last["episodes"] == best["episodes"] == 4
    rows = [json.loads(line) for line in (kept / "metrics.jsonl").read_text().splitlines()]
    table = grid_tables.offline_stopping(args.results / "offline").splitlines()
    expected = (
        f"| default | {episodes:,} | raw | 1 | {last['success_rate']:.2f} | {best['success_rate']:.2f} |"
    )
    assert table[2].startswith(expected)
    assert table[2].endswith(f"| {max(row['eval_success'] for row in rows):.2f} |")
    grid_offline.offline_grid(args)
    assert "kept in" in capsys.readouterr().out


def test_a_kept_offline_cell_trained_on_another_collection_of_its_dataset_is_not_reused(
    noisy_default, tmp_path, capsys
):
    """A dataset of the same name collected again with other content (another machine, another version)
    does not inherit the kept cells trained on the first: the recorded fingerprint must match."""
    episodes = LanroDataset(noisy_default).num_episodes
    argv = ["--skip-online", "--modes", "default", "--methods", "lcsac", "--seeds", "0"]
    argv += ["--episodes", str(episodes), "--offline-steps", "2", "--eval-episodes", "1"]
    args = paper_experiment.parse_args(
        [*argv, "--out", str(tmp_path / "out"), "--results", str(tmp_path / "kept")]
    )
    shutil.copytree(
        noisy_default, args.out / "data" / grid_offline.offline_dataset_name(args, "default", episodes, "raw")
    )
    grid_offline.offline_grid(args)
    kept = args.results / "offline" / f"default-{episodes}-raw-0"
    config = json.loads((kept / "config.json").read_text())
    assert config["dataset_fingerprints"] == [LanroDataset(noisy_default).fingerprint]
    capsys.readouterr()
    (kept / "config.json").write_text(json.dumps({**config, "dataset_fingerprints": ["0123456789abcdef"]}))
    grid_offline.offline_grid(args)
    said = capsys.readouterr().out
    assert "kept in" not in said and ": done before" in said  # the scratch run on this dataset, kept again
    assert json.loads((kept / "config.json").read_text()) == config
    config.pop("dataset_fingerprints")  # a cell kept before fingerprints were recorded: matched by name
    (kept / "config.json").write_text(json.dumps(config))
    grid_offline.offline_grid(args)
    assert "kept in" in capsys.readouterr().out


def test_the_curve_table_pairs_first_and_last_evaluations_and_pools_each_size(tmp_path):
    for seed, (first, last) in enumerate([(0.5, 0.3), (0.6, 0.3), (0.4, 0.3)]):
        kept_offline_run(tmp_path, f"default-500-heir-{seed}", [first, 0.4, last])
        kept_offline_run(tmp_path, f"shape-500-hipss-{seed}", [0.2, 0.2, 0.3])
        kept_offline_run(tmp_path, f"default-500-raw-{seed}", [0.1, 0.1, 0.1])
    table = grid_tables.offline_curves(tmp_path).splitlines()
    assert table[2] == (
        "| default | 500 | HEIR | 3 | 0.50 (1,000) / 0.40 (2,000) / 0.30 (3,000) | -0.20 (-0.45 to 0.05) |"
    )
    assert (
        table[4]
        == "| shape | 500 | HIPSS | 3 | 0.20 (1,000) / 0.20 (2,000) / 0.30 (3,000) | 0.10 (0.10 to 0.10) |"
    )
    # pooled: the six relabelled cells (three fall by 0.1-0.3, three rise by 0.1; sd 0.18, t 2.57), raw apart
    assert table[5] == "| every mode | 500 | HEIR and HIPSS | 6 | 3 of 6 cells fall | -0.05 (-0.23 to 0.13) |"
    assert table[6] == "| every mode | 500 | raw | 3 | 0 of 3 cells fall | 0.00 (0.00 to 0.00) |"


def test_the_best_policy_table_pairs_last_and_best_by_seed(tmp_path):
    for seed, (last, best) in enumerate([(0.2, 0.4), (0.3, 0.4), (0.1, 0.4)]):
        kept_offline_run(tmp_path, f"default-500-heir-{seed}", [0.5, 0.3])
        for which, rate in (("final", last), ("best", best)):
            summary = {"success_rate": rate, "episodes": 200}
            (tmp_path / f"default-500-heir-{seed}" / f"eval-{which}-200.json").write_text(json.dumps(summary))
    kept_offline_run(tmp_path, "default-500-raw-0", [0.1])  # no evaluations: left out
    table = grid_tables.offline_stopping(tmp_path).splitlines()
    assert table[2:] == [
        "| default | 500 | HEIR | 3 | 0.20 (0.00 to 0.45) | 0.40 (0.40 to 0.40) | 0.20 (-0.05 to 0.45) | "
        "0.50 (0.50 to 0.50) |"
    ]
    assert grid_tables.offline_stopping(tmp_path / "nothing") == ""
    for seed in range(3):  # the raw cells' best policies, 0.1 each: the gains of HEIR's best over them
        raw = tmp_path / f"default-500-raw-{seed}"
        raw.mkdir(exist_ok=True)
        (raw / "config.json").write_text('{"trainer": "offline", "mode": "default"}')
        (raw / "metrics.jsonl").write_text('{"updates": 1000, "eval_success": 0.1}\n')
        (raw / "eval-best-200.json").write_text(json.dumps({"success_rate": 0.1, "episodes": 200}))
    gains = grid_tables.offline_gains(tmp_path, "best").splitlines()
    assert gains[2] == (
        "| default | 500 | 3 | 0.10 (0.10 to 0.10) | 0.40 (0.40 to 0.40) | - | 0.30 (0.30 to 0.30) | - |"
    )


def test_an_interval_of_success_rates_stays_within_0_and_1_and_one_of_gains_does_not():
    rates = [0.0, 0.02, 0.1]
    assert grid_tables.mean_interval(rates, rate=True).startswith("0.04 (0.00 to ")
    assert grid_tables.mean_interval([-r for r in rates]).startswith("-0.04 (-0.17 to 0.09)")
    assert grid_tables.mean_interval([0.5]) == "0.50" and grid_tables.mean_interval([]) == "-"


def test_a_lender_dataset_without_its_model_is_named_with_the_fix(noisy_default, tmp_path):
    """Where the dataset the model would be trained on was relabelled already but its model is gone,
    the grid stops with what to remove rather than training nothing or failing inside lanro-relabel."""
    argv = ["--preset", "quarter", "--wrong-object-prob", "0.9", "--hipss-model-share", "0.5"]
    args = paper_experiment.parse_args([*argv, "--out", str(tmp_path)])
    episodes = LanroDataset(noisy_default).num_episodes
    names = [f"default-{episodes}-raw-w0.9", f"default-{episodes}-raw", f"default-{episodes}-hipss-held"]
    for name in names:  # the studied dataset, the lender's and the lender's relabelled one, by their names
        shutil.copytree(noisy_default, tmp_path / "data" / name)
    with pytest.raises(SystemExit, match=f"hipss-default-{episodes}-raw: remove the dataset"):
        grid_offline.offline_datasets(args, "default", episodes, {"hipss"})
    assert sorted(p.name for p in (tmp_path / "data").iterdir()) == sorted(names)  # nothing written


def final(folder: Path, success: float, episodes: int = 200, config: dict | None = None) -> None:
    """A kept online cell in ``folder`` with only its final evaluation (and ``config``, if given)."""
    folder.mkdir(parents=True)
    if config is not None:
        (folder / "config.json").write_text(json.dumps(config))
    summary = {"success_rate": success, "episodes": episodes}
    (folder / f"eval-final-{episodes}.json").write_text(json.dumps(summary))


def test_a_variant_of_the_grids_loop_is_paired_by_seed_with_the_grids_cells(tmp_path):
    ablations, grid = tmp_path / "ablations", tmp_path / "grid"
    for seed, (here, there) in enumerate([(0.3, 0.1), (0.4, 0.1)]):
        final(ablations / f"shape-heir-quarter-target-entropy-0-s{seed}", here)
        final(grid / f"shape-heir-{seed}", there)
    final(ablations / "default-none-quarter-target-entropy-0-s0", 0.5)
    final(grid / "default-lcsac-0", 0.4)
    final(ablations / "color-heir-quarter-target-entropy-0-s0", 0.2)  # no grid cell: not paired
    final(ablations / "default-heir-alpha-0.2-s0", 0.9)  # not of the grid's loop: not paired
    final(grid / "default-heir-0", 0.1)
    # a variant of the grid as it runs now pairs with the current grid, not the first
    current = tmp_path / "current"
    final(ablations / "default-heir-grid-self-imitation-s0", 0.6)
    final(current / "default-heir-0", 0.45)
    table = online_ablations.against_grid(ablations, grid, current).splitlines()
    assert table[2:] == [
        "| grid-self-imitation | default | HEIR | 0 | 0.60 | 0.45 | 0.15 |",
        "| quarter-target-entropy-0 | default | LCSAC | 0 | 0.50 | 0.40 | 0.10 |",
        # the gains 0.2 and 0.3: 0.25 +- 12.706 * 0.0707 / sqrt(2)
        "| quarter-target-entropy-0 | shape | HEIR | 0, 1 | 0.35 (0.00 to 0.99) | 0.10 (0.10 to 0.10) "
        "| 0.25 (-0.39 to 0.89) |",
        # the gains 0.1, 0.2 and 0.3: 0.2 +- 4.303 * 0.1 / sqrt(3)
        "| quarter-target-entropy-0 | every cell | | 3 pairs | | | 0.20 (-0.05 to 0.45) |",
    ]


def test_two_configurations_of_the_online_grid_are_paired_cell_by_cell(tmp_path):
    new, old = tmp_path / "new", tmp_path / "old"
    for name, (here, there) in {"default-heir-0": (0.5, 0.4), "default-heir-1": (0.35, 0.4)}.items():
        final(new / name, here)
        final(old / name, there)
    final(new / "shape-heir-0", 0.3)  # only in one of them: not paired
    final(new / "color-heir-0", 0.2)
    final(old / "color-heir-0", 0.1, episodes=400)  # another evaluation: not paired
    table = grid_tables.online_against(new, old).splitlines()
    assert table[2:] == [
        "| default-heir-0 | 0.500 | 0.400 | +0.100 |",
        "| default-heir-1 | 0.350 | 0.400 | -0.050 |",
        # 0.025 +- 12.706 * 0.1061 / sqrt(2)
        "| every shared cell (2, 1 lower) | | | 0.02 (-0.93 to 0.98) |",
    ]
    assert grid_tables.online_against(new, tmp_path / "none") == ""


def test_the_online_methods_are_paired_by_seed_within_a_mode(tmp_path):
    def cell(name: str, mode: str, hindsight: str, seed: int, success: float, episodes: int = 200) -> None:
        final(tmp_path / name, success, episodes, {"mode": mode, "hindsight": hindsight, "seed": seed})

    for seed, (lcsac, hipss) in enumerate([(0.335, 0.345), (0.21, 0.25), (0.315, 0.37)]):
        cell(f"colorshape-lcsac-{seed}", "colorshape", "none", seed, lcsac)
        cell(f"colorshape-hipss-{seed}", "colorshape", "hipss", seed, hipss)
    cell("colorshape-heir-0", "colorshape", "heir", 0, 0.15)
    cell("colorshape-heir-1", "colorshape", "heir", 1, 0.09, episodes=400)  # another evaluation: not paired
    cell("default-heir-0", "default", "heir", 0, 0.8)  # no other method in its mode: no row
    table = grid_tables.online_gains(tmp_path).splitlines()
    assert table[2:] == [
        "| colorshape | HEIR - LCSAC | 1 | s0 -0.185 | -0.185 |",
        # 0.035 +- 4.303 * 0.0229 / sqrt(3)
        "| colorshape | HIPSS - LCSAC | 3 | s0 +0.010, s1 +0.040, s2 +0.055 | +0.035 (-0.022 to +0.092) |",
        "| colorshape | HIPSS - HEIR | 1 | s0 +0.195 | +0.195 |",
    ]
    assert grid_tables.online_gains(tmp_path / "none") == ""


def written_before_the_ensemble(config: dict) -> dict:
    """``config`` as a run wrote it before the critic ensemble, the language gate and the target
    entropy were settings (two critics as ``twin_critics``)."""
    old = json.loads(json.dumps(config))
    for name in ("critics", "target_critics", "language_gate", "target_entropy"):
        old["sac"].pop(name)
    old["sac"]["twin_critics"] = True
    return old


def test_a_kept_online_cell_is_reused_only_while_lanro_train_resolves_its_command_to_the_same_config(
    tmp_path,
):
    args = paper_experiment.parse_args(["--preset", "quarter", "--skip-offline"])
    resolved = grid_cells.resolved_online_config(paper_experiment.online_cell(args, "shape", "heir", 1))
    kept = tmp_path / "shape-heir-1"
    kept.mkdir()
    (kept / "metrics.jsonl").write_text('{"epoch": 15, "eval_success": 0.2}\n')
    settings = {"seed": 1, "online_config": resolved}
    written = json.loads(json.dumps(resolved))  # as config.json holds it
    (kept / "config.json").write_text(json.dumps(written))
    assert grid_cells.kept_finished(kept, 15, "epoch", settings)
    # written before the ensemble and the language gate existed: still the same config
    before = written_before_the_ensemble(written)
    before["sac"]["target_entropy"] = written["sac"]["target_entropy"]
    (kept / "config.json").write_text(json.dumps(before))
    assert grid_cells.kept_finished(kept, 15, "epoch", settings)
    # written before the target entropy was a setting, so steered towards -|A|: not today's default
    assert written["sac"]["target_entropy"] == 0.0
    (kept / "config.json").write_text(json.dumps(written_before_the_ensemble(written)))
    assert not grid_cells.kept_finished(kept, 15, "epoch", settings)
    # a default of lanro-train changed since (here the temperature's target): run again, not reused
    changed = json.loads(json.dumps(written))
    changed["sac"]["target_entropy"] = -3.0
    (kept / "config.json").write_text(json.dumps(changed))
    assert not grid_cells.kept_finished(kept, 15, "epoch", settings)
    (kept / "config.json").write_text('{"trainer": "online"}')  # not a config lanro-train can read
    assert not grid_cells.kept_finished(kept, 15, "epoch", settings)


def test_a_kept_offline_cell_is_reused_only_while_lanro_train_resolves_its_command_to_the_same_config(
    tmp_path,
):
    args = paper_experiment.parse_args(["--preset", "quarter", "--skip-online", "--bc-weight", "10"])
    settings = grid_offline.offline_settings(args, "default", 1000, "heir", 2)
    assert settings["dataset"] == "default-1000-heir-held"  # the preset relabels with the held rule
    kept = tmp_path / "default-1000-heir-held-2"
    kept.mkdir()
    (kept / "metrics.jsonl").write_text('{"updates": 3000, "eval_success": 0.3}\n')
    written = {**settings["offline_config"], "datasets": ["/elsewhere/data/default-1000-heir-held"]}
    (kept / "config.json").write_text(json.dumps(written))
    assert grid_cells.kept_finished(kept, 3000, "updates", settings)
    assert written["sac"]["bc_weight"] == 10.0 and written["relabel_ratio"] == 0.25
    # written before the ensemble and the language gate existed: still the same config
    (kept / "config.json").write_text(json.dumps(written_before_the_ensemble(written)))
    assert grid_cells.kept_finished(kept, 3000, "updates", settings)
    # a setting the named fields never listed (the discount) differs: run again, not reused
    changed = json.loads(json.dumps(written))
    changed["sac"]["gamma"] = 0.95
    (kept / "config.json").write_text(json.dumps(changed))
    assert not grid_cells.kept_finished(kept, 3000, "updates", settings)
    other = {**written, "datasets": ["/elsewhere/data/default-1000-heir-held-k16"]}  # another dataset
    (kept / "config.json").write_text(json.dumps(other))
    assert not grid_cells.kept_finished(kept, 3000, "updates", settings)
    (kept / "config.json").write_text('{"trainer": "offline"}')  # not a config lanro-train can read
    assert not grid_cells.kept_finished(kept, 3000, "updates", settings)


def test_the_kept_cells_check_finds_a_cell_that_no_longer_matches_its_grid_command(tmp_path, capsys):
    """``paper_experiment.py --check-kept`` is the check a researcher runs after changing a default (it
    replaces tests that failed whenever a default changed): a kept cell whose config is what its grid
    command resolves to passes, one edited to another setting is listed, and the check exits 1."""
    source = paper_experiment.RESULTS / "quarter" / "online" / "default-heir-0"
    for name in ("default-heir-0", "default-lcsac-1"):
        kept = tmp_path / "quarter" / "online" / name
        kept.mkdir(parents=True)
        config = json.loads((source / "config.json").read_text())
        if name == "default-lcsac-1":
            config = {**config, "hindsight": "none", "seed": 1, "sac": {**config["sac"], "gamma": 0.9}}
        (kept / "config.json").write_text(json.dumps(config))
    stale = tmp_path / "quarter" / "online" / "default-lcsac-1"
    assert paper_experiment.stale_kept_cells(tmp_path) == [stale]
    assert paper_experiment.check_kept(tmp_path) == 1
    assert "stale: " in capsys.readouterr().out


def test_the_commands_the_demo_suggests_next_are_accepted():
    """``lanro-demo``'s closing lines name a grid command and a training command: both parse."""
    from lanro.demo.cli import NEXT_STEPS

    lines = NEXT_STEPS.replace("\\\n", " ").splitlines()
    grid = next(line for line in lines if "paper_experiment.py" in line).split("paper_experiment.py")[1]
    args = paper_experiment.parse_args(grid.split())
    assert args.episodes == [500, 1000] and args.seeds == [0, 1, 2] and args.skip_online
    training = next(line for line in lines if "lanro-train" in line).split("lanro-train")[1]
    assert accepted(training.split()).hindsight == "heir"


def test_kept_files_record_paths_relative_to_their_run(tmp_path):
    """What the harness keeps names the run's inputs and checkpoint relative to the run, never by this
    machine's absolute paths; and no committed file under results/ holds one."""
    import re

    import results_files

    run = tmp_path / "scratch" / "offline" / "default-1000-heir-0"
    run.mkdir(parents=True)
    dataset = tmp_path / "scratch" / "data" / "default-1000-heir"
    (run / "config.json").write_text(json.dumps({"trainer": "offline", "datasets": [str(dataset)]}))
    (run / "metrics.jsonl").write_text('{"updates": 1}\n')
    kept = results_files.keep(run, tmp_path / "kept")
    assert json.loads((kept / "config.json").read_text())["datasets"] == ["../../data/default-1000-heir"]
    assert (kept / "metrics.jsonl").read_text() == '{"updates": 1}\n'
    report = {"checkpoint": str(run / "checkpoints" / "latest" / "agent"), "videos": []}
    assert results_files.portable_report(report, run)["checkpoint"] == "checkpoints/latest/agent"
    absolute = re.compile(r'"/(?:work|tmp|root|home|usr|opt|var|mnt)/')
    committed = [
        path
        for path in results_files.RESULTS.rglob("*")
        if path.suffix in (".json", ".jsonl") and absolute.search(path.read_text(encoding="utf-8"))
    ]
    assert committed == [], committed[:5]
