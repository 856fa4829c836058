"""An LCSAC actor as a policy of the collect stage's interface (``reset(obs, seed)``, ``act(obs)``), so
rollouts, evaluation and recording reuse ``lanro.collect.rollout``."""

from __future__ import annotations

import numpy as np
import torch

from lanro.train.networks import Actor, Instructions
from lanro.train.normaliser import ObservationNormaliser


class AgentPolicy:
    """Acts with an actor and a normaliser: sampled actions, or the mean with ``deterministic``."""

    def __init__(self, actor: Actor, normaliser: ObservationNormaliser, deterministic: bool = False) -> None:
        self.actor = actor
        self.normaliser = normaliser
        self.deterministic = deterministic
        self.generator = torch.Generator().manual_seed(0)

    def reset(self, observation: dict, seed: int | None = None) -> None:
        """Seed the action noise for the episode."""
        if seed is not None:
            self.generator = torch.Generator().manual_seed(int(seed))

    @torch.no_grad()
    def act(self, observation: dict) -> np.ndarray:
        """One action in [-1, 1]^A for one observation dict."""
        obs = self.normaliser.normalise(
            torch.as_tensor(observation["observation"], dtype=torch.float32)[None]
        )
        tokens = Instructions(torch.as_tensor(observation["instruction"], dtype=torch.int64)[None])
        if self.deterministic:
            action = self.actor.deterministic(obs, tokens)
        else:
            action = self.actor.sample(obs, tokens, self.generator)[0]
        return action[0].numpy()
