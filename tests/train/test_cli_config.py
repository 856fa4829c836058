"""What ``lanro-train --online`` resolves its options to: the defaults, and the paper's preset."""

from __future__ import annotations

import pytest

from lanro.train.arguments import build_parser
from lanro.train.run_settings import new_config


def resolved(*argv: str):
    config, _, _, _ = new_config(build_parser().parse_args(["--online", "--hindsight", "heir", *argv]))
    return config


STEPS_PER_EPISODE = 50


def env_steps(config) -> int:
    per_epoch = config.cycles * config.workers * config.episodes_per_worker * STEPS_PER_EPISODE
    return config.epochs * per_epoch


def test_the_defaults_are_the_ablations_loop_at_a_quarter_of_the_papers_env_steps():
    config = resolved()
    assert config.relabel_share == "fixed" and config.k == 2 and config.n_step == 1
    assert config.sac.hidden_layers == 1 and config.sac.critics == 2
    assert (config.cycles, config.episodes_per_worker, config.updates_per_cycle) == (25, 16, 120)
    quarter = {"default": 400_000, "color": 600_000, "shape": 600_000, "colorshape": 1_000_000}
    for mode, budget in quarter.items():
        assert env_steps(resolved("--mode", mode)) == budget
    # 4x the paper's updates per true env step
    paper = resolved("--preset", "paper")
    per_step = config.updates_per_cycle / (config.workers * config.episodes_per_worker * STEPS_PER_EPISODE)
    paper_per_step = paper.updates_per_cycle / (paper.workers * paper.episodes_per_worker * STEPS_PER_EPISODE)
    assert per_step == 4 * paper_per_step


def test_the_paper_preset_is_the_authors_loop_with_the_fixed_share():
    config = resolved("--preset", "paper", "--mode", "colorshape")
    assert config.relabel_share == "fixed" and config.workers == 16 and config.epochs == 50
    assert (config.cycles, config.episodes_per_worker, config.updates_per_cycle) == (50, 2, 30)
    assert env_steps(config) == 4_000_000
    assert config.sac.critics == 1 and not config.sac.clip_target


def test_explicit_loop_options_win_over_the_defaults_and_the_preset():
    for preset in ([], ["--preset", "paper"]):
        config = resolved(*preset, "--cycles", "3", "--episodes-per-worker", "1", "--updates-per-cycle", "7")
        assert (config.cycles, config.episodes_per_worker, config.updates_per_cycle) == (3, 1, 7)


@pytest.mark.parametrize("share", ["capped", "fixed"])
def test_an_explicit_share_wins_over_the_preset(share):
    assert resolved("--preset", "paper", "--relabel-share", share).relabel_share == share
    assert resolved("--relabel-share", share).relabel_share == share


def test_the_relabel_reward_rule_is_the_papers_unless_asked():
    assert resolved().relabel_reward == "signal"
    assert resolved("--relabel-reward", "held").sampling().relabel.reward_rule == "held"


def test_a_critic_ensemble_and_the_single_critic_shorthand_resolve():
    ensemble = resolved("--critics", "5", "--target-critics", "2").sac
    assert (ensemble.critics, ensemble.target_critics, ensemble.ensemble) == (5, 2, True)
    assert resolved("--single-critic").sac.critics == 1
    assert not resolved().sac.ensemble
    # an explicit count wins over the paper preset's single critic, as the loop options do
    assert resolved("--preset", "paper", "--critics", "5").sac.critics == 5


def test_the_target_entropy_resolves_and_is_refused_with_a_fixed_temperature(capsys):
    from lanro.train.cli import main

    # online the temperature steers towards entropy 0; the paper's preset and a fixed temperature keep
    # SAC's usual -|A| (None) and no target
    assert resolved().sac.target_entropy == 0.0
    assert resolved("--preset", "paper").sac.target_entropy is None
    assert resolved("--alpha", "0.2").sac.target_entropy is None
    assert resolved("--target-entropy", "-1").sac.target_entropy == -1.0
    assert resolved("--preset", "paper", "--target-entropy", "-1").sac.target_entropy == -1.0
    assert main(["--online", "--alpha", "0.1", "--target-entropy", "0"]) == 2
    assert "--target-entropy does not apply with --alpha" in capsys.readouterr().err


def test_the_language_gate_is_off_unless_asked():
    assert not resolved().sac.language_gate
    assert resolved("--language-gate").sac.language_gate
