"""The LCSAC networks of SPEC §4: a language encoder, a tanh-Gaussian actor and a Q critic.

Observations reaching these modules are already normalised (see ``normaliser.py``).
"""

from __future__ import annotations

import math

import torch
import torch.nn.functional as F
from torch import nn

LOG_STD_MIN, LOG_STD_MAX = -20.0, 2.0
HALF_LOG_2PI = 0.5 * math.log(2 * math.pi)
LOG_2 = math.log(2.0)
OBS_FEATURES, LANGUAGE_FEATURES, HIDDEN = 128, 32, 256


class Instructions:
    """A batch of instruction tokens, deduplicated once: ``unique`` (U, L) rows and ``inverse`` (B,)
    such that ``unique[inverse]`` is the batch. Every language encoder of an update shares it."""

    def __init__(self, tokens: torch.Tensor) -> None:
        tokens = tokens.to(torch.int64)
        base = int(tokens.max()) + 1 if tokens.numel() else 1
        powers = base ** torch.arange(tokens.shape[1], dtype=torch.int64)
        codes = tokens @ powers  # exact: one integer per distinct row (vocabularies are small)
        unique_codes, self.inverse = torch.unique(codes, return_inverse=True)
        first = torch.full((len(unique_codes),), len(codes), dtype=torch.int64)
        first.scatter_reduce_(0, self.inverse, torch.arange(len(codes)), reduce="amin")
        self.unique = tokens[first]


class LanguageEncoder(nn.Module):
    """Word embedding (size 32, padding 0) or one-hot words, then a 1-layer GRU (32): its output at the
    last word (padding at the end is skipped).

    A batch holds few distinct instructions (at most 81 in ColorShape), so the GRU runs once per
    distinct instruction and the features are gathered back; gradients flow through the gather, so
    this is exactly the per-row computation, at a fraction of the cost.
    """

    def __init__(self, vocabulary_size: int, one_hot: bool = False, size: int = LANGUAGE_FEATURES) -> None:
        super().__init__()
        self.vocabulary_size = vocabulary_size
        self.one_hot = one_hot
        self.embedding = None if one_hot else nn.Embedding(vocabulary_size, size, padding_idx=0)
        self.gru = nn.GRU(vocabulary_size if one_hot else size, size, batch_first=True)

    def forward(self, instructions: Instructions) -> torch.Tensor:
        """(B, 32) features of a deduplicated instruction batch."""
        return self.encode(instructions.unique)[instructions.inverse]

    def encode(self, tokens: torch.Tensor) -> torch.Tensor:
        """Features of every row of ``tokens``, computed row by row (no deduplication)."""
        if self.one_hot:
            words = F.one_hot(tokens, self.vocabulary_size).float()
        else:
            words = self.embedding(tokens)
        outputs, last = self.gru(words)
        lengths = (tokens != 0).sum(dim=1)
        if bool((lengths == tokens.shape[1]).all()):
            return last[0]
        index = (lengths.clamp_min(1) - 1).view(-1, 1, 1).expand(-1, 1, outputs.shape[-1])
        return outputs.gather(1, index).squeeze(1)


class Actor(nn.Module):
    """pi(a | o, g): obs features Linear(obs -> 128) + ReLU and language features (32), then
    Linear(160 -> 256) + ReLU -> mean and log-std heads; a tanh-squashed Gaussian.

    The 160 -> 256 layer is applied as the sum of its observation and language parts, the language part
    once per distinct instruction: the same function as on the concatenation, with less work.
    """

    def __init__(self, observation_size: int, action_size: int, vocabulary_size: int, one_hot: bool = False):
        super().__init__()
        fan_in = OBS_FEATURES + LANGUAGE_FEATURES
        self.language = LanguageEncoder(vocabulary_size, one_hot)
        self.observation = nn.Sequential(nn.Linear(observation_size, OBS_FEATURES), nn.ReLU(inplace=True))
        self.trunk = nn.Linear(fan_in, HIDDEN)
        self.mean = nn.Linear(HIDDEN, action_size)
        self.log_std = nn.Linear(HIDDEN, action_size)

    def distribution(self, obs: torch.Tensor, tokens: Instructions) -> tuple[torch.Tensor, torch.Tensor]:
        """Mean and log-std (clamped to [-20, 2]) of the pre-squash Gaussian."""
        language = self.language.encode(tokens.unique)[tokens.inverse]
        features = torch.relu(self.trunk(torch.cat([self.observation(obs), language], dim=1)))
        return self.mean(features), self.log_std(features).clamp(LOG_STD_MIN, LOG_STD_MAX)

    def sample(
        self, obs: torch.Tensor, tokens: Instructions, generator: torch.Generator | None = None
    ) -> tuple[torch.Tensor, torch.Tensor]:
        """A reparameterised squashed action in [-1, 1] and its log-probability (B,)."""
        mean, log_std = self.distribution(obs, tokens)
        std = log_std.exp()
        noise = torch.randn(mean.shape, generator=generator, dtype=mean.dtype, device=mean.device)
        raw = mean + std * noise
        action = torch.tanh(raw)
        log_prob = (-0.5 * noise.pow(2) - log_std).sum(dim=1) - HALF_LOG_2PI * mean.shape[1]
        # log |d tanh(u)/du| = 2 (log 2 - u - softplus(-2u)), numerically stable
        log_prob = log_prob - (2 * (LOG_2 - raw - F.softplus(-2 * raw))).sum(dim=1)
        return action, log_prob

    def deterministic(self, obs: torch.Tensor, tokens: Instructions) -> torch.Tensor:
        """tanh of the mean: the evaluation action."""
        return torch.tanh(self.distribution(obs, tokens)[0])


class Critic(nn.Module):
    """Q(o, a, g): obs features Linear(obs -> 128) + ReLU, action features Linear(A -> 128) + ReLU and its
    own language encoder (32), then Linear(288 -> 256) + ReLU -> Linear(256 -> 1).

    As in the actor, the 288 -> 256 layer is applied part by part, its language part once per distinct
    instruction.
    """

    def __init__(self, observation_size: int, action_size: int, vocabulary_size: int, one_hot: bool = False):
        super().__init__()
        fan_in = 2 * OBS_FEATURES + LANGUAGE_FEATURES
        self.language = LanguageEncoder(vocabulary_size, one_hot)
        self.observation = nn.Sequential(nn.Linear(observation_size, OBS_FEATURES), nn.ReLU(inplace=True))
        self.action = nn.Sequential(nn.Linear(action_size, OBS_FEATURES), nn.ReLU(inplace=True))
        self.head = nn.Linear(fan_in, HIDDEN)
        self.out = nn.Linear(HIDDEN, 1)

    def forward(self, obs: torch.Tensor, action: torch.Tensor, tokens: Instructions) -> torch.Tensor:
        """(B,) Q values."""
        language = self.language.encode(tokens.unique)[tokens.inverse]
        hidden = self.head(torch.cat([self.observation(obs), self.action(action), language], dim=1))
        return self.out(torch.relu(hidden)).squeeze(1)


class Critics(nn.Module):
    """``count`` independent critics evaluated on the same inputs: (count, B) Q values."""

    def __init__(
        self,
        observation_size: int,
        action_size: int,
        vocabulary_size: int,
        one_hot: bool = False,
        count: int = 2,
    ):
        super().__init__()
        self.members = nn.ModuleList(
            Critic(observation_size, action_size, vocabulary_size, one_hot) for _ in range(count)
        )

    def forward(self, obs: torch.Tensor, action: torch.Tensor, tokens: Instructions) -> torch.Tensor:
        """(count, B) Q values."""
        return torch.stack([critic(obs, action, tokens) for critic in self.members])
