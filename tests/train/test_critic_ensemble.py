"""A critic ensemble (REDQ's rule): the Bellman target is the minimum over a random subset of the target
critics, the actor follows the ensemble's mean, and the draw is part of the seeded state."""

import dataclasses

import pytest
import torch

from lanro.agent.checkpoint import load_agent, save_agent
from lanro.agent.lcsac import LcsacAgent, SacConfig
from lanro.agent.networks import Instructions
from lanro.agent.policy_value import policy_value
from lanro.agent.squashed_gaussian import squashed_sample

from .test_agent import SIZES, agent, critics_with_state_parts, fixed_batch


def _losses_by_hand(learner: LcsacAgent, batch, members: list[int]) -> tuple[float, float]:
    """The critic and actor losses the update should report when its target is the minimum over
    ``members`` (and the actor follows the critics' mean for an ensemble, their minimum otherwise).

    It replays the update's own draws from a copy of the agent's generator: the subset first (when
    the agent draws one), then the next action, then the policy's action."""
    generator = torch.Generator().set_state(learner.generator.get_state())
    if learner.config.ensemble:
        torch.randperm(learner.config.critics, generator=generator)
    tokens = Instructions(batch.instruction)
    state = learner.normaliser.normalise(batch.state)
    next_state = learner.normaliser.normalise(batch.next_state)
    with torch.no_grad():
        next_action, next_log_prob = squashed_sample(
            *learner.actor.distribution(next_state, tokens), generator
        )
        next_q = learner.targets(next_state, next_action, tokens)[members].min(dim=0).values
        target = batch.reward + learner.config.gamma * (1 - batch.terminated) * (
            next_q - learner.alpha * next_log_prob
        )
        target = target.clamp(learner.q_min, 0.0)
        q = learner.critics(state, batch.action, tokens)
        critic_loss = float(((q - target) ** 2).mean(dim=1).sum())
        action, log_prob = squashed_sample(*learner.actor.distribution(state, tokens), generator)
        q_pi = learner.critics(state, action, tokens)
        q_pi = q_pi.mean(dim=0) if learner.config.ensemble else q_pi.min(dim=0).values
        return critic_loss, float((learner.alpha * log_prob - q_pi).mean())


def _drawn(learner: LcsacAgent) -> list[int]:
    """The subset the agent's next update will draw."""
    generator = torch.Generator().set_state(learner.generator.get_state())
    drawn = torch.randperm(learner.config.critics, generator=generator)[: learner.config.target_critics]
    return sorted(int(i) for i in drawn)


def _spread_targets(learner: LcsacAgent) -> None:
    """Target critics that disagree, so that which ones the minimum takes shows in the loss."""
    with torch.no_grad():
        for index, target in enumerate(learner.targets.members):
            target.out.bias.add_(-3.0 * index)


def test_an_ensemble_target_is_the_minimum_over_the_drawn_subset_and_its_actor_follows_the_mean():
    learner, batch = agent(critics=5, target_critics=2), fixed_batch()
    _spread_targets(learner)
    differences = []
    for _ in range(6):
        critic_loss, actor_loss = _losses_by_hand(learner, batch, _drawn(learner))
        over_all, _ = _losses_by_hand(learner, batch, list(range(5)))
        reported = learner.update(batch)
        assert reported["critic_loss"] == pytest.approx(critic_loss, rel=1e-4)
        assert reported["actor_loss"] == pytest.approx(actor_loss, rel=1e-4, abs=1e-5)
        differences.append(abs(reported["critic_loss"] - over_all) / abs(over_all))
    assert max(differences) > 1e-2  # the subset matters on these critics


def test_without_an_ensemble_the_target_is_the_minimum_over_every_critic():
    learner, batch = agent(critics=3, target_critics=3), fixed_batch()
    _spread_targets(learner)
    critic_loss, actor_loss = _losses_by_hand(learner, batch, [0, 1, 2])
    reported = learner.update(batch)
    assert reported["critic_loss"] == pytest.approx(critic_loss, rel=1e-4)
    assert reported["actor_loss"] == pytest.approx(actor_loss, rel=1e-4, abs=1e-5)


def test_the_drawn_subsets_vary_and_repeat_with_the_seed():
    def draws(seed: int) -> list[tuple[int, ...]]:
        learner = LcsacAgent(SIZES, SacConfig(critics=6, target_critics=2), seed=seed)
        members = list(learner.targets.members)
        return [tuple(members.index(m) for m in learner.target_members()) for _ in range(20)]

    first = draws(3)
    assert first == draws(3)
    assert len(set(first)) > 5 and all(len(set(subset)) == 2 for subset in first)
    assert first != draws(4)


def test_two_critics_with_a_two_critic_target_update_as_before():
    """The default is not an ensemble: no draw from the generator, the same update as a config that
    never heard of ensembles (critics and target critics equal)."""
    a, b = agent(), agent(critics=2, target_critics=2)
    assert not a.config.ensemble and not b.config.ensemble
    for _ in range(3):
        assert a.update(fixed_batch()) == b.update(fixed_batch())


@pytest.mark.parametrize("count", [2, 4])
def test_an_ensemble_policy_value_is_the_mean_through_frozen_critics(count):
    critics, batch, parts = critics_with_state_parts(count)
    action = batch.action.clone().requires_grad_(True)
    value = policy_value(critics, parts, action, "mean")
    value.sum().backward()
    with torch.no_grad():
        expected = torch.stack(
            [c.q_from(p.clone(), batch.action) for c, p in zip(critics, parts, strict=True)]
        )
    torch.testing.assert_close(value, expected.mean(dim=0))
    assert not torch.allclose(value, expected.min(dim=0).values)
    assert bool(action.grad.abs().sum() > 0)
    assert all(p.grad is None for critic in critics for p in critic.parameters())


def test_an_ensemble_learns_trains_every_critic_and_round_trips(tmp_path):
    learner, batch = agent(critics=4, target_critics=2), fixed_batch()
    before = [critic.out.weight.detach().clone() for critic in learner.critics.members]
    first = [learner.update(batch)["critic_loss"] for _ in range(5)]
    for _ in range(150):
        last = learner.update(batch)["critic_loss"]
    assert last < 0.5 * sum(first) / len(first)
    for old, critic in zip(before, learner.critics.members, strict=True):
        assert not torch.equal(old, critic.out.weight)
    save_agent(learner, tmp_path / "agent", {"vocabulary": []})
    loaded, _ = load_agent(tmp_path / "agent")
    assert loaded.config == learner.config and len(loaded.targets.members) == 4

    # the generator travels with the checkpoint, so a resumed run draws the same subsets
    def draws(which: LcsacAgent) -> list[list[int]]:
        members = list(which.targets.members)
        return [[members.index(m) for m in which.target_members()] for _ in range(10)]

    assert draws(loaded) == draws(learner)
    assert loaded.update(batch) == learner.update(batch)


def test_configs_written_with_the_old_twin_critics_flag_still_load():
    fields = SacConfig().as_dict()
    del fields["critics"], fields["target_critics"]
    assert SacConfig.from_dict({**fields, "twin_critics": True}) == SacConfig()
    assert SacConfig.from_dict({**fields, "twin_critics": False}).critics == 1
    assert SacConfig.from_dict(SacConfig(critics=5).as_dict()) == SacConfig(critics=5)


def test_more_target_critics_than_critics_are_refused_and_old_configs_load_as_used():
    with pytest.raises(ValueError, match="more than the 2 critics"):
        SacConfig(critics=2, target_critics=3)
    assert SacConfig(critics=1).target_critics == 1
    old = {**SacConfig().as_dict(), "critics": 1, "target_critics": 2}  # as --preset paper recorded it
    assert SacConfig.from_dict(old).target_critics == 1


def test_a_critic_count_below_one_is_refused():
    for bad in ({"critics": 0}, {"target_critics": 0}):
        with pytest.raises(ValueError, match="at least 1"):
            dataclasses.replace(SacConfig(), **bad)
