"""A trained LCSAC actor as a policy of the environment's interface (``reset(obs, seed)``,
``act(obs)``), so every stage rolls it out with ``lanro.runtime.rollout``: :class:`AgentPolicy` acts,
:class:`PolicySnapshot` carries its weights to worker processes and Ray actors, and
:class:`MappedPolicy` re-encodes another mode's instructions into the policy's vocabulary."""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
import torch

from lanro.agent.checkpoint import AgentCheckpointError
from lanro.agent.lcsac import Sizes
from lanro.agent.networks import Actor, Instructions, LanguageFeatures, hidden_layers_of, language_gated
from lanro.agent.normaliser import ObservationNormaliser
from lanro.agent.squashed_gaussian import squashed_sample
from lanro.env.modes import Mode


class AgentPolicy:
    """Acts with an actor and a normaliser: sampled actions, or the mean with ``deterministic``.

    The instruction's language features are encoded once per instruction and episode (an episode's
    instruction does not change), not at every step: the same numbers, at less than half the cost of
    an action (docs/benchmarks.md). :meth:`reset` forgets them, so a policy whose actor was trained
    between episodes never acts on stale features."""

    def __init__(self, actor: Actor, normaliser: ObservationNormaliser, deterministic: bool = False) -> None:
        self.actor = actor
        self.normaliser = normaliser
        self.deterministic = deterministic
        self.generator = torch.Generator().manual_seed(0)
        self._language: tuple[np.ndarray, LanguageFeatures] | None = None

    def reset(self, observation: dict, seed: int | None = None) -> None:
        """Seed the action noise for the episode (and forget the last instruction's features)."""
        self._language = None
        if seed is not None:
            self.generator = torch.Generator().manual_seed(int(seed))

    def _language_of(self, instruction: np.ndarray) -> LanguageFeatures:
        tokens = np.asarray(instruction)
        if self._language is None or not np.array_equal(self._language[0], tokens):
            device = self.normaliser.device
            batch = Instructions(torch.as_tensor(tokens, dtype=torch.int64, device=device)[None])
            self._language = (tokens.copy(), self.actor.language(batch))
        return self._language[1]

    @torch.no_grad()
    def act(self, observation: dict) -> np.ndarray:
        """One action in [-1, 1]^A for one observation dict (computed on the actor's device)."""
        device = self.normaliser.device
        obs = self.normaliser.normalise(
            torch.as_tensor(observation["observation"], dtype=torch.float32, device=device)[None]
        )
        mean, log_std = self.actor.distribution_from(obs, self._language_of(observation["instruction"]))
        if self.deterministic:
            action = torch.tanh(mean)
        else:
            action = squashed_sample(mean, log_std, self.generator)[0]
        return action[0].cpu().numpy()


@dataclass(frozen=True)
class PolicySnapshot:
    """What a worker needs to act: actor weights and normaliser statistics, as numpy arrays."""

    actor: dict[str, np.ndarray]
    normaliser: dict[str, np.ndarray]

    @classmethod
    def of(cls, actor: Actor, normaliser: ObservationNormaliser) -> PolicySnapshot:
        """Copy the current weights."""
        return cls(
            actor={k: v.detach().cpu().numpy().copy() for k, v in actor.state_dict().items()},
            normaliser={k: v.cpu().numpy().copy() for k, v in normaliser.state().items()},
        )

    def policy(self, sizes: Sizes, one_hot: bool, deterministic: bool) -> AgentPolicy:
        """An :class:`AgentPolicy` with these weights."""
        layers, gated = hidden_layers_of(self.actor), language_gated(self.actor)
        actor = Actor(sizes.observation, sizes.action, sizes.vocabulary, one_hot, layers, gated)
        actor.load_state_dict({k: torch.from_numpy(v) for k, v in self.actor.items()})
        normaliser = ObservationNormaliser(sizes.observation)
        normaliser.load_state({k: torch.from_numpy(v) for k, v in self.normaliser.items()})
        return AgentPolicy(actor, normaliser, deterministic)


class VocabularyMapping:
    """Re-encodes the environment's instruction tokens into the policy's vocabulary."""

    def __init__(self, env_vocabulary: tuple[str, ...], policy_vocabulary: list[str], mode: Mode) -> None:
        missing = sorted(set(env_vocabulary) - set(policy_vocabulary))
        if missing:
            raise AgentCheckpointError(
                f"the policy's vocabulary lacks the {mode.value} words {', '.join(missing)}: "
                "evaluate it on the mode it was trained in, or train on this mode"
            )
        index = {word: i for i, word in enumerate(policy_vocabulary)}
        self.table = np.array([index[word] for word in env_vocabulary], dtype=np.int64)

    def __call__(self, tokens: np.ndarray) -> np.ndarray:
        """The same words as policy tokens."""
        return self.table[np.asarray(tokens, dtype=np.int64)]


class MappedPolicy:
    """An :class:`AgentPolicy` fed re-encoded instructions."""

    def __init__(self, policy: AgentPolicy, mapping: VocabularyMapping) -> None:
        self.policy, self.mapping = policy, mapping

    def reset(self, observation: dict, seed: int | None = None) -> None:
        """Reset the wrapped policy."""
        self.policy.reset(observation, seed)

    def act(self, observation: dict) -> np.ndarray:
        """Act on the re-encoded observation."""
        return self.policy.act({**observation, "instruction": self.mapping(observation["instruction"])})
