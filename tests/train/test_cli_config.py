"""What ``lanro-train --online`` resolves its options to: the defaults, and the paper's preset."""

from __future__ import annotations

import pytest

from lanro.train.cli import build_parser, new_config


def resolved(*argv: str):
    config, _, _, _ = new_config(build_parser().parse_args(["--online", "--hindsight", "heir", *argv]))
    return config


def test_the_defaults_cap_the_relabelled_share_and_use_k_per_episode():
    config = resolved()
    assert config.relabel_share == "capped" and config.k == 2 and config.n_step == 1
    assert config.sac.hidden_layers == 1 and config.sac.twin_critics


def test_the_paper_preset_is_the_authors_loop_with_the_fixed_share():
    config = resolved("--preset", "paper", "--mode", "colorshape")
    assert config.relabel_share == "fixed" and config.workers == 16 and config.epochs == 50
    assert not config.sac.twin_critics and not config.sac.clip_target


@pytest.mark.parametrize("share", ["capped", "fixed"])
def test_an_explicit_share_wins_over_the_preset(share):
    assert resolved("--preset", "paper", "--relabel-share", share).relabel_share == share
    assert resolved("--relabel-share", share).relabel_share == share


def test_the_relabel_reward_rule_is_the_papers_unless_asked():
    assert resolved().relabel_reward == "signal"
    assert resolved("--relabel-reward", "held").sampling().reward == "held"
