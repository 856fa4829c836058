"""The plain reference update (``lanro.agent.reference_update``) changes an agent exactly as the fast
update does: the same losses and the same weights after several updates, for the settings that change
the update's path (learned and fixed temperature, cloning, one-hot words, an ensemble, one critic,
target normalisation, deeper and gated networks)."""

from __future__ import annotations

import numpy as np
import pytest
import torch

from lanro.agent.batch import Batch
from lanro.agent.lcsac import LcsacAgent, SacConfig, Sizes
from lanro.agent.reference_update import reference_update

SIZES = Sizes(observation=10, action=3, vocabulary=9)


def batch_of(size: int = 128, seed: int = 0) -> Batch:
    rng = np.random.default_rng(seed)
    tokens = np.stack(
        [np.full(size, 8), np.full(size, 7), rng.choice([1, 3, 5], size), rng.choice([6, 0], size)], 1
    )
    state = rng.normal(size=(size, 10))
    return Batch.from_numpy(
        state,
        tokens,
        rng.uniform(-1, 1, (size, 3)),
        -rng.integers(0, 2, size),
        state + 0.01,
        rng.integers(0, 2, size),
    )


@pytest.mark.parametrize(
    "settings",
    [
        {},
        {"alpha": 0.1, "bc_weight": 1.0, "one_hot": True},
        {"critics": 4, "target_critics": 2},
        {"critics": 1, "clip_target": False, "target_entropy": 0.0},
        {"bc_normalise": True, "bc_weight": 0.4, "hidden_layers": 2, "language_gate": True},
    ],
    ids=["default", "fixed-alpha-bc-one-hot", "ensemble", "one-critic-unclipped", "td3bc-deeper-gated"],
)
def test_the_reference_update_is_the_fast_update(settings):
    config = SacConfig(batch_size=128, target_every=2, **settings)
    fast, plain = LcsacAgent(SIZES, config, seed=5), LcsacAgent(SIZES, config, seed=5)
    batch = batch_of()
    for agent in (fast, plain):
        agent.normaliser.update(batch.state.numpy())
    for step in range(4):
        ours, reference = fast.update(batch), reference_update(plain, batch)
        for key in ours:
            assert ours[key] == pytest.approx(reference[key], rel=1e-4, abs=1e-5), (step, key)
    mine, theirs = (
        [*a.actor.parameters(), *a.critics.parameters(), *a.targets.parameters(), a.log_alpha]
        for a in (fast, plain)
    )
    for left, right in zip(mine, theirs, strict=True):
        torch.testing.assert_close(left, right, rtol=1e-4, atol=5e-5)
    assert fast.updates == plain.updates == 4


def test_the_reference_update_learns_something_the_check_can_see():
    """The comparison above is not vacuous: the weights move, and another batch gives another agent."""
    config = SacConfig(batch_size=128)
    agent, other = LcsacAgent(SIZES, config, seed=5), LcsacAgent(SIZES, config, seed=5)
    before = [p.detach().clone() for p in agent.actor.parameters()]
    reference_update(agent, batch_of(seed=0))
    reference_update(other, batch_of(seed=1))
    assert any(not torch.equal(b, p) for b, p in zip(before, agent.actor.parameters(), strict=True))
    assert any(
        not torch.equal(a, b) for a, b in zip(agent.actor.parameters(), other.actor.parameters(), strict=True)
    )
