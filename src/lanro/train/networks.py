"""The LCSAC networks of SPEC §4: a language encoder, a tanh-Gaussian actor and a Q critic.

Observations reaching these modules are already normalised (see ``normaliser.py``).
"""

from __future__ import annotations

import torch
import torch.nn.functional as F
from torch import nn

LOG_STD_MIN, LOG_STD_MAX = -20.0, 2.0
OBS_FEATURES, LANGUAGE_FEATURES, HIDDEN = 128, 32, 256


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

    def forward(self, tokens: torch.Tensor) -> torch.Tensor:
        """(B, L) int64 tokens -> (B, 32) features."""
        unique, inverse = torch.unique(tokens, dim=0, return_inverse=True)
        return self.encode(unique)[inverse]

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
    """pi(a | o, g): obs features (128) and language features -> 256 -> mean, log-std; tanh-squashed."""

    def __init__(self, observation_size: int, action_size: int, vocabulary_size: int, one_hot: bool = False):
        super().__init__()
        self.language = LanguageEncoder(vocabulary_size, one_hot)
        self.observation = nn.Sequential(nn.Linear(observation_size, OBS_FEATURES), nn.ReLU())
        self.trunk = nn.Sequential(nn.Linear(OBS_FEATURES + LANGUAGE_FEATURES, HIDDEN), nn.ReLU())
        self.mean = nn.Linear(HIDDEN, action_size)
        self.log_std = nn.Linear(HIDDEN, action_size)

    def distribution(self, obs: torch.Tensor, tokens: torch.Tensor) -> tuple[torch.Tensor, torch.Tensor]:
        """Mean and log-std (clamped to [-20, 2]) of the pre-squash Gaussian."""
        features = self.trunk(torch.cat([self.observation(obs), self.language(tokens)], dim=1))
        return self.mean(features), self.log_std(features).clamp(LOG_STD_MIN, LOG_STD_MAX)

    def sample(
        self, obs: torch.Tensor, tokens: torch.Tensor, generator: torch.Generator | None = None
    ) -> tuple[torch.Tensor, torch.Tensor]:
        """A reparameterised squashed action in [-1, 1] and its log-probability (B,)."""
        mean, log_std = self.distribution(obs, tokens)
        std = log_std.exp()
        noise = torch.randn(mean.shape, generator=generator, dtype=mean.dtype, device=mean.device)
        raw = mean + std * noise
        action = torch.tanh(raw)
        log_prob = (-0.5 * noise.pow(2) - log_std - 0.5 * torch.log(torch.tensor(2 * torch.pi))).sum(dim=1)
        # log |d tanh(u)/du| = 2 (log 2 - u - softplus(-2u)), numerically stable
        log_prob = log_prob - (2 * (torch.log(torch.tensor(2.0)) - raw - F.softplus(-2 * raw))).sum(dim=1)
        return action, log_prob

    def deterministic(self, obs: torch.Tensor, tokens: torch.Tensor) -> torch.Tensor:
        """tanh of the mean: the evaluation action."""
        return torch.tanh(self.distribution(obs, tokens)[0])


class Critic(nn.Module):
    """Q(o, a, g): obs features (128), action features Linear(A -> 128) + ReLU and its own language
    encoder -> 256 -> Q."""

    def __init__(self, observation_size: int, action_size: int, vocabulary_size: int, one_hot: bool = False):
        super().__init__()
        self.language = LanguageEncoder(vocabulary_size, one_hot)
        self.observation = nn.Sequential(nn.Linear(observation_size, OBS_FEATURES), nn.ReLU())
        self.action = nn.Sequential(nn.Linear(action_size, OBS_FEATURES), nn.ReLU())
        self.head = nn.Sequential(
            nn.Linear(2 * OBS_FEATURES + LANGUAGE_FEATURES, HIDDEN), nn.ReLU(), nn.Linear(HIDDEN, 1)
        )

    def forward(self, obs: torch.Tensor, action: torch.Tensor, tokens: torch.Tensor) -> torch.Tensor:
        """(B,) Q values."""
        features = torch.cat([self.observation(obs), self.action(action), self.language(tokens)], dim=1)
        return self.head(features).squeeze(1)
