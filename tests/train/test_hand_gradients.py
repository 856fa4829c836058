"""The update's hand-written backward pass (the grouped GRU) against autograd, the agent's
plain-autograd switch (``Kernels``) giving the same updates, and the squashed Gaussian sample."""

import numpy as np
import pytest
import torch
from torch import nn

from lanro.agent.batch import Batch
from lanro.agent.grouped_gru import grouped_gru
from lanro.agent.lcsac import Kernels, LcsacAgent, SacConfig, Sizes
from lanro.agent.networks import last_words
from lanro.agent.squashed_gaussian import squashed_sample

PADDED = torch.tensor([[8, 7, 5, 6], [4, 7, 3, 0], [4, 2, 0, 0], [8, 7, 1, 6], [5, 0, 0, 0]])
FULL = torch.tensor([[8, 7, 5, 6], [8, 7, 1, 6], [4, 7, 3, 6]])


def stacked_grus(count: int, vocabulary: int = 9, size: int = 5, dtype=torch.float64):
    torch.manual_seed(0)
    grus = [nn.GRU(size, size, batch_first=True).to(dtype) for _ in range(count)]
    tables = [torch.randn(vocabulary, size, dtype=dtype) for _ in range(count)]
    parameters = [
        torch.stack(tables),
        torch.stack([g.weight_ih_l0 for g in grus]).detach(),
        torch.stack([g.weight_hh_l0 for g in grus]).detach(),
        torch.stack([g.bias_ih_l0 for g in grus]).detach(),
        torch.stack([g.bias_hh_l0 for g in grus]).detach(),
    ]
    return grus, [p.requires_grad_() for p in parameters]


@pytest.mark.parametrize("tokens", [PADDED, FULL], ids=["padded", "full-length"])
def test_grouped_gru_passes_gradcheck(tokens):
    _, parameters = stacked_grus(3)
    last = last_words(tokens) if bool((tokens == 0).any()) else None
    assert torch.autograd.gradcheck(lambda *p: grouped_gru(*p, tokens, last), parameters)


@pytest.mark.parametrize("tokens", [PADDED, FULL], ids=["padded", "full-length"])
def test_grouped_gru_equals_each_nn_gru_with_its_gradients(tokens):
    grus, parameters = stacked_grus(3)
    padded = bool((tokens == 0).any())
    last = last_words(tokens)
    features = grouped_gru(*parameters, tokens, last if padded else None)
    upstream = torch.randn_like(features)
    (features * upstream).sum().backward()
    for index, gru in enumerate(grus):
        table = parameters[0].detach()[index].clone().requires_grad_()
        outputs, _ = gru(nn.functional.embedding(tokens, table))
        alone = outputs[torch.arange(len(tokens)), last]
        torch.testing.assert_close(features[index], alone)
        (alone * upstream[index]).sum().backward()
        theirs = [
            table.grad,
            gru.weight_ih_l0.grad,
            gru.weight_hh_l0.grad,
            gru.bias_ih_l0.grad,
            gru.bias_hh_l0.grad,
        ]
        for mine, expected in zip(parameters, theirs, strict=True):
            torch.testing.assert_close(mine.grad[index], expected)


@pytest.mark.parametrize("outputs", ["both", "action", "log_prob"])
def test_squashed_sample_passes_gradcheck(outputs):
    torch.manual_seed(1)
    mean = torch.randn(6, 3, dtype=torch.float64, requires_grad=True)
    log_std = (torch.randn(6, 3, dtype=torch.float64) - 1).requires_grad_()

    def sample(m, s):
        action, log_prob = squashed_sample(m, s, torch.Generator().manual_seed(4))
        return {"both": (action, log_prob), "action": action, "log_prob": log_prob}[outputs]

    assert torch.autograd.gradcheck(sample, (mean, log_std))


def test_squashed_sample_is_the_tanh_transformed_gaussian():
    mean = torch.randn(64, 3, dtype=torch.float64)
    log_std = torch.randn(64, 3, dtype=torch.float64) * 0.5 - 1
    action, log_prob = squashed_sample(mean, log_std, torch.Generator().manual_seed(3))
    noise = torch.randn(mean.shape, generator=torch.Generator().manual_seed(3), dtype=torch.float64)
    torch.testing.assert_close(action, torch.tanh(mean + log_std.exp() * noise))
    squashed = torch.distributions.TransformedDistribution(
        torch.distributions.Normal(mean, log_std.exp()), [torch.distributions.TanhTransform()]
    )
    torch.testing.assert_close(log_prob, squashed.log_prob(action).sum(1))


@pytest.mark.parametrize(
    "kernels",
    [Kernels.plain(), Kernels(grouped_gru=False)],
    ids=["plain", "plain-gru"],
)
@pytest.mark.parametrize(("alpha", "bc_weight", "one_hot"), [(None, 0.0, False), (0.1, 1.0, True)])
def test_the_plain_autograd_path_gives_the_same_updates(kernels, alpha, bc_weight, one_hot):
    """The hand-written backward pass, switched to plain autograd, leaves three updates unchanged."""
    sizes = Sizes(observation=10, action=3, vocabulary=9)
    config = SacConfig(batch_size=128, alpha=alpha, bc_weight=bc_weight, one_hot=one_hot, target_every=2)
    rng = np.random.default_rng(0)
    tokens = np.stack(
        [np.full(128, 8), np.full(128, 7), rng.choice([1, 3, 5], 128), rng.choice([6, 0], 128)], 1
    )
    state = rng.normal(size=(128, 10))
    batch = Batch.from_numpy(
        state,
        tokens,
        rng.uniform(-1, 1, (128, 3)),
        -rng.integers(0, 2, 128),
        state + 0.01,
        rng.integers(0, 2, 128),
    )
    agents = [LcsacAgent(sizes, config, seed=5), LcsacAgent(sizes, config, seed=5, kernels=kernels)]
    for agent in agents:
        agent.normaliser.update(batch.state.numpy())
    for _ in range(3):
        fast, plain = (agent.update(batch) for agent in agents)
        for key in fast:
            assert fast[key] == pytest.approx(plain[key], rel=1e-4, abs=1e-5), key
    mine, theirs = (
        [*a.actor.parameters(), *a.critics.parameters(), *a.targets.parameters(), a.log_alpha] for a in agents
    )
    for left, right in zip(mine, theirs, strict=True):
        torch.testing.assert_close(left, right, rtol=1e-4, atol=5e-5)
