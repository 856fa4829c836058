"""The LCSAC update on fixed batches: finite losses, learning critic, temperature, target networks."""

import numpy as np
import pytest
import torch

from lanro.agent.batch import Batch
from lanro.agent.lcsac import LcsacAgent, SacConfig, Sizes
from lanro.agent.networks import Actor, Critic, Instructions, LanguageEncoder, encode_together
from lanro.agent.policy_value import policy_value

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
    assert not torch.equal(first.head_state.weight, second.head_state.weight)
    assert len(agent(critics=1).critics.members) == 1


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
        torch.testing.assert_close(encoder(instructions).rows(), encoder.encode(tokens))


def test_bc_term_pulls_the_policy_towards_the_data():
    learner, batch = agent(bc_weight=5.0), fixed_batch()
    for _ in range(150):
        metrics = learner.update(batch)
    assert metrics["bc_loss"] < 0.3


def test_split_critic_head_is_one_layer_on_the_concatenation():
    torch.manual_seed(1)
    critic = Critic(10, 3, 9)
    batch = fixed_batch(32)
    tokens = Instructions(batch.instruction)
    obs_features = torch.relu(critic.observation(batch.state))
    action_features = torch.relu(critic.action(batch.action))
    language = critic.language.encode(batch.instruction)
    # the paper's 288-wide layer (docs/training.md), rebuilt from the two blocks
    w_state = critic.head_state.weight
    weight = torch.cat([w_state[:, :128], critic.head_action.weight, w_state[:, 128:]], dim=1)
    joined = torch.cat([obs_features, action_features, language], dim=1)
    hidden = torch.relu(joined @ weight.t() + critic.head_state.bias)
    expected = critic.out(hidden).squeeze(1)
    torch.testing.assert_close(critic(batch.state, batch.action, tokens), expected)


def test_actor_language_block_per_instruction_is_the_layer_on_the_concatenation():
    torch.manual_seed(5)
    actor = Actor(10, 3, 9)
    batch = fixed_batch(64)
    features = torch.relu(actor.observation(batch.state))
    language = actor.language.encode(batch.instruction)
    hidden = torch.relu(actor.trunk(torch.cat([features, language], dim=1)))
    expected_mean, expected_log_std = actor.heads(hidden).chunk(2, dim=1)
    mean, log_std = actor.distribution(batch.state, Instructions(batch.instruction))
    torch.testing.assert_close(mean, expected_mean)
    torch.testing.assert_close(log_std, expected_log_std.clamp(-20, 2))


def test_hidden_layer_in_place_on_last_use_equals_the_copy():
    torch.manual_seed(6)
    critic = Critic(10, 3, 9)
    batch = fixed_batch(32)
    state_part = critic.state_part(batch.state, critic.language(Instructions(batch.instruction)))
    kept = critic.q_from(state_part, batch.action)
    torch.testing.assert_close(critic.q_from(state_part, batch.action, last_use=True), kept)


def critics_with_state_parts(count: int) -> tuple[list[Critic], Batch, list[torch.Tensor]]:
    """``count`` fresh critics (seeded), a 64-row batch and each critic's detached state part of it."""
    torch.manual_seed(2)
    critics = [Critic(10, 3, 9) for _ in range(count)]
    batch = fixed_batch(64)
    tokens = Instructions(batch.instruction)
    parts = [critic.state_part(batch.state, critic.language(tokens)).detach() for critic in critics]
    return critics, batch, parts


@pytest.mark.parametrize("count", [1, 2, 3])
def test_policy_value_is_the_minimum_through_frozen_critics_with_autograd_s_gradient(count):
    """Each row backpropagated through its minimising critic alone equals autograd through all of them."""
    critics, batch, parts = critics_with_state_parts(count)
    kept = [part.clone() for part in parts]
    upstream = torch.randn(64)  # a different weight per row checks that rows keep their own gradient

    reference_action = batch.action.clone().requires_grad_(True)
    for critic in critics:
        critic.requires_grad_(False)
    values = torch.stack([c.q_from(p.clone(), reference_action) for c, p in zip(critics, parts, strict=True)])
    reference = values.min(dim=0).values
    (reference * upstream).sum().backward()
    for critic in critics:
        critic.requires_grad_(True)

    action = batch.action.clone().requires_grad_(True)
    value = policy_value(critics, parts, action)
    (value * upstream).sum().backward()

    torch.testing.assert_close(value, reference)
    torch.testing.assert_close(action.grad, reference_action.grad, rtol=1e-5, atol=1e-7)
    assert bool(action.grad.abs().sum() > 0)
    if count > 1:  # the minimum really switches between critics on this batch
        assert len(set(values.argmin(dim=0).tolist())) > 1
    assert all(p.grad is None for critic in critics for p in critic.parameters())
    for part, before in zip(parts, kept, strict=True):
        torch.testing.assert_close(part, before, rtol=0, atol=0)


@pytest.mark.parametrize(
    ("alpha", "bc_weight", "normalise"),
    [(0.1, 0.0, False), (None, 0.0, False), (None, 2.0, False), (0.1, 2.0, False), (0.1, 0.4, True)],
    ids=["fixed", "auto", "auto-bc", "bc", "bc-normalised"],
)
def test_one_backward_gives_each_network_its_own_loss_gradient(alpha, bc_weight, normalise):
    """The simultaneous update equals separate critic, actor and temperature steps from the same
    starting point, with a fixed or auto-tuned temperature and with or without the BC term (raw, or
    with the SAC part divided by the mean |Q| as TD3+BC)."""
    config = SacConfig(
        batch_size=256, alpha=alpha, bc_weight=bc_weight, bc_normalise=normalise, target_every=1000
    )
    batch = fixed_batch()
    batch.terminated[::7] = 1.0  # some terminal transitions: no bootstrap there
    learner = LcsacAgent(SIZES, config, seed=3)
    reference = LcsacAgent(SIZES, config, seed=3)
    for made in (learner, reference):
        made.normaliser.update(batch.state.numpy())
    learner.update(batch)

    # reference: the same losses, each backpropagated alone, with the same noise draws
    state = reference.normaliser.normalise(batch.state)
    next_state = reference.normaliser.normalise(batch.next_state)
    tokens = Instructions(batch.instruction)
    generator = reference.generator
    temperature = reference.alpha  # auto-tuned: the one before this update's step
    not_done = 1.0 - batch.terminated
    with torch.no_grad():
        next_action, next_log_prob = reference.actor.sample(next_state, tokens, generator)
        next_q = reference.targets(next_state, next_action, tokens).min(dim=0).values
        soft_next = next_q - temperature * next_log_prob
        target = (batch.reward + 0.98 * not_done * soft_next).clamp(reference.q_min, 0.0)
    action, log_prob = reference.actor.sample(state, tokens, generator)
    q_data = reference.critics(state, batch.action, tokens)
    critic_loss = ((q_data - target) ** 2).mean(dim=1).sum()
    reference.critic_optimiser.zero_grad()
    critic_loss.backward()
    critic_grads = [p.grad.clone() for p in reference.critics.parameters()]
    reference.critics.requires_grad_(False)
    q_pi = reference.critics(state, action, tokens).min(dim=0).values
    actor_loss = (temperature * log_prob - q_pi).mean()
    if normalise:
        actor_loss = actor_loss / q_pi.detach().abs().mean()
    if bc_weight:
        bc_loss = ((reference.actor.deterministic(state, tokens) - batch.action) ** 2).mean()
        actor_loss = actor_loss + bc_weight * bc_loss
    reference.actor_optimiser.zero_grad()
    actor_loss.backward(retain_graph=True)
    reference.critics.requires_grad_(True)
    if alpha is None:
        target_entropy = -3.0
        alpha_loss = -(reference.log_alpha * (log_prob.detach() + target_entropy)).mean()
        reference.alpha_optimiser.zero_grad()
        alpha_loss.backward()
        reference.alpha_optimiser.step()
    for p, grad in zip(reference.critics.parameters(), critic_grads, strict=True):
        p.grad = grad
    reference.critic_optimiser.step()
    reference.actor_optimiser.step()
    for mine, theirs in zip(
        [*learner.critics.parameters(), *learner.actor.parameters(), learner.log_alpha],
        [*reference.critics.parameters(), *reference.actor.parameters(), reference.log_alpha],
        strict=True,
    ):
        # one Adam step moves a parameter by up to the learning rate (1e-3); rounding in the two orders
        # of summation can tip a near-zero gradient's step by a few 1e-6, a wrong gradient by ~1e-3
        torch.testing.assert_close(mine, theirs, rtol=1e-5, atol=2e-5)
    if alpha is None:  # the temperature did move, and the next update uses the tuned one
        assert learner.alpha != pytest.approx(0.2, abs=1e-6)


def test_grouped_language_encoding_equals_each_encoder():
    torch.manual_seed(4)
    tokens = torch.tensor([[8, 7, 5, 6], [8, 7, 1, 6], [4, 7, 3, 0], [8, 7, 5, 6], [4, 2, 0, 0]])
    instructions = Instructions(tokens)
    for one_hot in (False, True):
        encoders = [LanguageEncoder(9, one_hot=one_hot) for _ in range(3)]
        encoders[2].requires_grad_(False)
        together = encode_together(encoders, instructions)
        for encoder, features in zip(encoders, together, strict=True):
            torch.testing.assert_close(features.rows(), encoder.encode(tokens), rtol=1e-5, atol=1e-6)
        assert together[0].unique.requires_grad and not together[2].unique.requires_grad
        # gradients reach each encoder's own parameters as if it ran alone
        together[1].rows().pow(2).sum().backward()
        alone = LanguageEncoder(9, one_hot=one_hot)
        alone.load_state_dict(encoders[1].state_dict())
        alone.encode(tokens).pow(2).sum().backward()
        for mine, theirs in zip(encoders[1].parameters(), alone.parameters(), strict=True):
            torch.testing.assert_close(mine.grad, theirs.grad, rtol=1e-5, atol=1e-6)
        assert all(p.grad is None or not p.grad.any() for p in encoders[0].parameters())


def test_an_n_step_discount_replaces_gamma_in_the_bellman_target():
    import dataclasses

    base = fixed_batch()
    ones = torch.ones(len(base))
    # a discount of 0 bootstraps nothing, like a termination; a discount of gamma is one-step SAC
    cut = agent().update(dataclasses.replace(base, discount=torch.zeros(len(base))))
    ended = agent().update(dataclasses.replace(base, terminated=ones))
    assert cut == ended
    gamma = agent().config.gamma
    plain = agent().update(base)
    explicit = agent().update(dataclasses.replace(base, discount=torch.full((len(base),), gamma)))
    assert plain["critic_loss"] == pytest.approx(explicit["critic_loss"], rel=1e-6)
    assert plain["critic_loss"] != cut["critic_loss"]


def test_deeper_networks_learn_and_round_trip(tmp_path):
    from lanro.agent.checkpoint import load_agent, save_agent
    from lanro.agent.policy import AgentPolicy, PolicySnapshot

    deep, batch = agent(hidden_layers=3), fixed_batch()
    assert len(deep.actor.deeper) == 2 and all(len(c.deeper) == 2 for c in deep.critics.members)
    first = [deep.update(batch)["critic_loss"] for _ in range(5)]
    for _ in range(200):
        last = deep.update(batch)["critic_loss"]
    assert last < 0.5 * np.mean(first)
    save_agent(deep, tmp_path / "agent", {"vocabulary": []})
    loaded, _ = load_agent(tmp_path / "agent")
    for name, value in deep.critics.state_dict().items():
        assert torch.equal(loaded.critics.state_dict()[name], value)
    observation = {
        "observation": np.linspace(-1, 1, SIZES.observation),
        "instruction": np.array([8, 7, 3, 6]),
    }
    snapshot = PolicySnapshot.of(deep.actor, deep.normaliser).policy(SIZES, one_hot=False, deterministic=True)
    expected = AgentPolicy(deep.actor, deep.normaliser, deterministic=True).act(observation)
    np.testing.assert_array_equal(snapshot.act(observation), expected)


def test_the_paper_depth_keeps_the_initial_weights():
    plain, explicit = (
        LcsacAgent(SIZES, SacConfig(), seed=3),
        LcsacAgent(SIZES, SacConfig(hidden_layers=1), seed=3),
    )
    for name, value in plain.critics.state_dict().items():
        assert torch.equal(explicit.critics.state_dict()[name], value)
    assert not any(key.startswith("deeper") for key in plain.actor.state_dict())


def per_step_action(trained, observation, deterministic, generator):
    """The action of the policy as it was: the instruction encoded anew for this step."""
    obs = trained.normaliser.normalise(torch.as_tensor(observation["observation"], dtype=torch.float32)[None])
    tokens = Instructions(torch.as_tensor(observation["instruction"])[None])
    with torch.no_grad():
        if deterministic:
            return trained.actor.deterministic(obs, tokens)[0].numpy()
        return trained.actor.sample(obs, tokens, generator)[0][0].numpy()


@pytest.mark.parametrize("deterministic", [False, True])
def test_a_policy_encoding_its_instruction_once_acts_exactly_as_encoding_it_every_step(deterministic):
    from lanro.agent.policy import AgentPolicy

    trained = agent()
    policy = AgentPolicy(trained.actor, trained.normaliser, deterministic=deterministic)
    generator = torch.Generator().manual_seed(11)
    rng = np.random.default_rng(5)
    instructions = [np.array([8, 7, 3, 6]), np.array([8, 7, 5, 6])]
    policy.reset({}, seed=11)
    for step in range(30):
        # the instruction switches mid-episode once: a changed instruction is encoded anew
        observation = {
            "observation": rng.normal(size=SIZES.observation),
            "instruction": instructions[step >= 15],
        }
        expected = per_step_action(trained, observation, deterministic, generator)
        np.testing.assert_array_equal(policy.act(observation), expected)
    # trained between episodes: reset forgets the features, so the next action uses the new weights
    for _ in range(20):
        trained.update(fixed_batch())
    policy.reset({}, seed=11)
    expected = per_step_action(trained, observation, deterministic, torch.Generator().manual_seed(11))
    np.testing.assert_array_equal(policy.act(observation), expected)


def test_the_target_entropy_sets_where_the_temperature_steers():
    """The temperature loss is -log(alpha) (log pi + target): the default target is -|A|; a higher one
    shifts the loss by -log(alpha) times the difference and raises the temperature where the default
    lowers it. A fixed temperature with a target is refused."""
    batch = fixed_batch()
    default, higher = agent(), agent(target_entropy=3.0)
    assert default.target_entropy == -SIZES.action and higher.target_entropy == 3.0
    log_alpha = float(default.log_alpha.detach())
    shown = default.update(batch), higher.update(batch)
    assert shown[0]["entropy"] == pytest.approx(shown[1]["entropy"], abs=1e-6)  # the same first step
    shift = -log_alpha * (3.0 - (-SIZES.action))
    assert shown[1]["alpha_loss"] - shown[0]["alpha_loss"] == pytest.approx(shift, abs=1e-5)
    # the untrained policy's entropy lies between the two targets: one temperature falls, one rises
    assert -SIZES.action < shown[0]["entropy"] < 3.0
    assert default.alpha < 0.2 < higher.alpha
    with pytest.raises(ValueError, match="target_entropy: it steers the auto-tuned temperature"):
        SacConfig(alpha=0.1, target_entropy=0.0)


def test_a_language_gate_starts_as_the_ungated_network_then_learns_per_instruction(tmp_path):
    """Gated networks start with every gate at 1, so their first update is the ungated one's (same
    seed, same weights, same losses); training then makes the gates differ between instructions, and
    a gated agent round-trips through its checkpoint and a worker's policy snapshot."""
    from lanro.agent.checkpoint import load_agent, save_agent
    from lanro.agent.policy import AgentPolicy, PolicySnapshot

    plain, gated, batch = agent(), agent(language_gate=True), fixed_batch()
    assert not any(key.startswith("gate.") for key in plain.actor.state_dict())
    for name, value in plain.critics.state_dict().items():
        assert torch.equal(gated.critics.state_dict()[name], value)
    shown = plain.update(batch), gated.update(batch)
    for name in ("critic_loss", "actor_loss", "alpha_loss", "q"):
        assert shown[1][name] == pytest.approx(shown[0][name], rel=1e-6), name
    for _ in range(100):
        gated.update(batch)
    tokens = Instructions(torch.tensor([[8, 7, 1, 6], [8, 7, 5, 6]]))
    for network in (gated.actor, *gated.critics.members):
        language = network.language(tokens)
        gates = network.gate.gates(language.unique).detach()
        assert not torch.allclose(gates[0], gates[1], atol=1e-3)  # two colours, two gates
    save_agent(gated, tmp_path / "agent", {"vocabulary": []})
    loaded, _ = load_agent(tmp_path / "agent")
    assert loaded.config.language_gate
    for name, value in gated.critics.state_dict().items():
        assert torch.equal(loaded.critics.state_dict()[name], value)
    observation = {
        "observation": np.linspace(-1, 1, SIZES.observation),
        "instruction": np.array([8, 7, 3, 6]),
    }
    snapshot = PolicySnapshot.of(gated.actor, gated.normaliser)
    snapshot = snapshot.policy(SIZES, one_hot=False, deterministic=True)
    expected = AgentPolicy(gated.actor, gated.normaliser, deterministic=True).act(observation)
    np.testing.assert_array_equal(snapshot.act(observation), expected)
