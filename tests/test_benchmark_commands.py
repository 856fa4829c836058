"""The training commands the experiment scripts under ``benchmarks/`` build are ones ``lanro-train``
accepts: every option parses and applies, so a grid cell never fails on its command line hours in."""

import sys
from pathlib import Path

import pytest

from lanro.commands import given_options
from lanro.train.cli import build_parser, check_options, new_config

sys.path.insert(0, str(Path(__file__).resolve().parents[1] / "benchmarks"))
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
@pytest.mark.parametrize("method", list(paper_experiment.METHODS))
def test_every_paper_experiment_cell_is_a_valid_command(preset, method):
    args = paper_experiment.parse_args(preset)
    for mode in paper_experiment.MODES:
        config = accepted(paper_experiment.online_cell(args, mode, method, seed=1))
        assert config.hindsight == paper_experiment.METHODS[method] and config.seed == 1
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
