"""The LCSAC update on fixed batches: finite losses, learning critic, temperature, target networks."""

import numpy as np
import pytest
import torch

from lanro.train.agent import LcsacAgent, SacConfig, Sizes
from lanro.train.batch import Batch
from lanro.train.networks import Instructions, LanguageEncoder

SIZES = Sizes(observation=10, action=3, vocabulary=9)


def fixed_batch(size=256, seed=0):
    rng = np.random.default_rng(seed)
    colours = rng.choice([1, 3, 5], size=size)
    state = rng.normal(size=(size, 10))
    return Batch.from_numpy(
        state,
        np.stack([np.full(size, 8), np.full(size, 7), colours, np.full(size, 6)], axis=1),
        rng.uniform(-1, 1, size=(size, 3)),
        np.where(colours == 5, 0.0, -1.0),
        state + 0.01,
        np.zeros(size),
    )


def agent(**overrides):
    config = SacConfig(batch_size=256, **overrides)
    made = LcsacAgent(SIZES, config, seed=3)
    made.normaliser.update(fixed_batch().state.numpy())
    return made


def test_losses_are_finite():
    metrics = agent().update(fixed_batch())
    assert all(np.isfinite(v) for v in metrics.values())
    assert set(metrics) >= {"critic_loss", "actor_loss", "alpha_loss", "alpha", "q", "entropy"}


def test_critic_loss_falls_on_a_fixed_batch():
    learner, batch = agent(), fixed_batch()
    first = [learner.update(batch)["critic_loss"] for _ in range(5)]
    for _ in range(200):
        last = learner.update(batch)["critic_loss"]
    assert last < 0.5 * np.mean(first)


def test_the_tuned_temperature_is_the_one_used_next():
    learner, batch = agent(), fixed_batch()
    before = learner.alpha
    learner.update(batch)
    tuned = float(learner.log_alpha.detach().exp())
    assert tuned != before
    assert learner.update(batch)["alpha"] == pytest.approx(tuned, rel=0, abs=0)


def test_fixed_temperature_never_changes():
    learner, batch = agent(alpha=0.05), fixed_batch()
    for _ in range(3):
        assert learner.update(batch)["alpha"] == 0.05


def test_target_networks_move_by_tau_every_second_update():
    learner, batch = agent(tau=0.05, target_every=2), fixed_batch()
    targets = [p.detach().clone() for p in learner.targets.parameters()]
    learner.update(batch)
    for old, new in zip(targets, learner.targets.parameters(), strict=True):
        torch.testing.assert_close(old, new, rtol=0, atol=0)  # no move after the first update
    learner.update(batch)
    for old, new, online in zip(
        targets, learner.targets.parameters(), learner.critics.parameters(), strict=True
    ):
        torch.testing.assert_close(new, 0.95 * old + 0.05 * online.detach(), rtol=1e-6, atol=1e-7)


def test_targets_start_equal_to_the_critics_and_twin_critics_differ():
    learner = agent()
    for target, online in zip(learner.targets.parameters(), learner.critics.parameters(), strict=True):
        torch.testing.assert_close(target, online)
    first, second = learner.critics.members
    assert not torch.equal(first.head.weight, second.head.weight)
    assert len(agent(twin_critics=False).critics.members) == 1


def test_same_seed_same_updates():
    a, b = agent(), agent()
    for _ in range(3):
        assert a.update(fixed_batch()) == b.update(fixed_batch())


def test_deduplicated_language_features_equal_the_per_row_ones():
    torch.manual_seed(0)
    for one_hot in (False, True):
        encoder = LanguageEncoder(9, one_hot=one_hot)
        tokens = torch.tensor([[8, 7, 5, 6], [8, 7, 1, 6], [8, 7, 5, 6], [4, 7, 3, 0], [4, 7, 3, 0]])
        instructions = Instructions(tokens)
        assert len(instructions.unique) == 3
        torch.testing.assert_close(encoder(instructions), encoder.encode(tokens))


def test_bc_term_pulls_the_policy_towards_the_data():
    learner, batch = agent(bc_weight=5.0), fixed_batch()
    for _ in range(150):
        metrics = learner.update(batch)
    assert metrics["bc_loss"] < 0.3
