"""The LCSAC agent (docs/training.md) and its single update step.

The update takes a :class:`Batch` and knows nothing about where it came from (replay buffer, dataset,
relabelling). It is the simultaneous SAC update of the original SAC implementation: the critic loss
(soft Bellman target from the target critics), the actor loss (through the critics as they are before
this update's step) and the temperature loss (towards the configured target entropy, when auto-tuned:
SAC's usual -|A| by default, 0 in the online trainer) are
computed from the same forward pass and stepped together; then every ``target_every`` updates a soft
target update by ``tau``. The temperature used in an update is the one the previous update tuned.

Sharing the forward pass is what makes it cheap: each critic computes its state block once for the data
action and the policy's action, the actor encodes the instructions once for the state and the next
state, and the language encoders of the actor, critics and targets run as one grouped GRU.
"""

from __future__ import annotations

import copy
from dataclasses import asdict, dataclass

import torch
import torch.nn.functional as F

from lanro.agent.batch import Batch
from lanro.agent.networks import Actor, Critic, Critics, Instructions, encode_each, encode_together, values_of
from lanro.agent.normaliser import ObservationNormaliser
from lanro.agent.policy_value import policy_value
from lanro.agent.squashed_gaussian import squashed_sample
from lanro.env.language import INSTRUCTION_LENGTH
from lanro.settings import SettingError


@dataclass(frozen=True)
class SacConfig:
    """LCSAC hyperparameters; the defaults are the paper's (docs/training.md) except ``critics``."""

    gamma: float = 0.98
    actor_lr: float = 1e-3
    critic_lr: float = 1e-3
    alpha_lr: float = 1e-3
    batch_size: int = 1024
    tau: float = 0.05
    target_every: int = 2
    alpha: float | None = None  # None: auto-tune; a number: fixed temperature
    initial_alpha: float = 0.2
    # the entropy the auto-tuned temperature steers the policy towards; None: -|A| (SAC's usual target,
    # -3 here); a higher one keeps the policy exploring longer
    target_entropy: float | None = None
    # the paper used one critic; two reduce overestimation (clipped double Q); more make an ensemble whose
    # Bellman target is the minimum over ``target_critics`` of them drawn at random each update and whose
    # actor follows their mean (REDQ's rule; docs/training.md)
    critics: int = 2
    target_critics: int | None = None  # None: two, or every critic when there are fewer
    one_hot: bool = False  # one-hot words instead of learned embeddings (worse in the paper's Table II)
    bc_weight: float = 0.0  # behaviour cloning term for offline training on narrow data
    # divide the SAC part of the actor loss by the batch's mean |Q| (TD3+BC's normalisation), so the BC
    # weight means the same whatever the scale of the returns
    bc_normalise: bool = False
    clip_target: bool = True  # clip Bellman targets to the reachable range [-1/(1-gamma), 0]
    hidden_layers: int = 1  # 256-unit layers after the joint one (1: the paper's networks)
    # the instruction scales the observation features of the actor and critics (networks.LanguageGate)
    language_gate: bool = False

    def __post_init__(self) -> None:
        if self.critics < 1:
            raise SettingError("critics", f"{self.critics}: must be at least 1")
        if self.target_critics is None:
            object.__setattr__(self, "target_critics", min(2, self.critics))
        if self.target_critics < 1:
            raise SettingError("target_critics", f"{self.target_critics}: must be at least 1")
        if self.target_critics > self.critics:
            raise SettingError(
                "target_critics",
                f"{self.target_critics} is more than the {self.critics} critics: the target takes its "
                "minimum over some of the critics, so use at most as many",
            )
        if self.alpha is not None and self.target_entropy is not None:
            raise SettingError(
                "target_entropy", "it steers the auto-tuned temperature: drop it or the fixed alpha"
            )

    @property
    def ensemble(self) -> bool:
        """Whether the Bellman target takes a random subset of the critics (more critics than
        ``target_critics``), and the actor their mean, rather than the minimum over all of them."""
        return self.critics > self.target_critics

    def as_dict(self) -> dict:
        """JSON-ready parameters."""
        return asdict(self)

    @classmethod
    def from_dict(cls, payload: dict) -> SacConfig:
        """The config from :meth:`as_dict`'s output, also from runs and checkpoints written before the
        critic count was a number (``twin_critics``: true for two critics, false for one)."""
        payload = dict(payload)
        if "twin_critics" in payload:
            twin = payload.pop("twin_critics")
            payload.setdefault("critics", 2 if twin else 1)
        if "critics" in payload and "target_critics" in payload:  # runs written before the check
            payload["target_critics"] = min(payload["target_critics"], payload["critics"])  # what was used
        return cls(**payload)


@dataclass(frozen=True)
class Kernels:
    """Which hand-written backward passes the update uses (docs/training.md). Only the grouped GRU's
    pays for its code in the interleaved A/B (``benchmarks/kernels_ab.py``); it has a plain-autograd
    path that gives the same update (tested equal), taken with ``Kernels.plain()``. Not part of a
    run's configuration: the results do not depend on it."""

    grouped_gru: bool = True  # the five language GRUs as one group with its own backward

    @classmethod
    def plain(cls) -> Kernels:
        """Plain autograd everywhere."""
        return cls(grouped_gru=False)


@dataclass(frozen=True)
class Sizes:
    """Sizes of the spaces an agent is built for."""

    observation: int
    action: int
    vocabulary: int
    instruction: int = INSTRUCTION_LENGTH


BC_ON = ("all", "achieving")  # the transitions behaviour cloning imitates (see cloning_loss)


def check_bc_on(bc_on: str) -> None:
    """Raise ValueError unless ``bc_on`` names which transitions behaviour cloning imitates."""
    if bc_on not in BC_ON:
        raise SettingError("bc_on", f"{bc_on!r}: choose one of {', '.join(BC_ON)}")


def cloning_loss(
    policy_action: torch.Tensor, action: torch.Tensor, cloned: torch.Tensor | None
) -> torch.Tensor:
    """Behaviour cloning: the mean squared error between the policy's and the data's actions, over every
    transition, or (``cloned``, 1.0 or 0.0 per transition) over the cloned ones only (0 when a batch
    holds none)."""
    if cloned is None:
        return F.mse_loss(policy_action, action)
    per_transition = (policy_action - action).pow(2).mean(dim=1)
    return (per_transition * cloned).sum() / cloned.sum().clamp_min(1.0)


class LcsacAgent:
    """Actor, critic(s), target critic(s), temperature and observation normaliser."""

    def __init__(
        self,
        sizes: Sizes,
        config: SacConfig,
        seed: int = 0,
        kernels: Kernels | None = None,
        device: torch.device | str = "cpu",
    ) -> None:
        """Networks initialised from ``seed`` on the CPU (the same weights on every device), then moved
        to ``device``; the sampling generator stays on the CPU (lanro.devices)."""
        self.sizes, self.config = sizes, config
        self.device = torch.device(device)
        self.kernels = kernels or Kernels()
        self._encode = encode_together if self.kernels.grouped_gru else encode_each
        with torch.random.fork_rng(devices=[]):
            torch.manual_seed(seed)
            self.actor = Actor(
                sizes.observation,
                sizes.action,
                sizes.vocabulary,
                config.one_hot,
                config.hidden_layers,
                config.language_gate,
            )
            self.critics = Critics(
                sizes.observation,
                sizes.action,
                sizes.vocabulary,
                config.one_hot,
                config.critics,
                config.hidden_layers,
                config.language_gate,
            )
        self.actor.to(self.device)
        self.critics.to(self.device)
        self.targets = copy.deepcopy(self.critics).requires_grad_(False)
        # loading a checkpoint copies into these same tensors, so the lists stay valid
        self._target_parameters = list(self.targets.parameters())
        self._online_parameters = list(self.critics.parameters())
        self.log_alpha = torch.tensor(
            [float(torch.log(torch.tensor(config.alpha or config.initial_alpha)))],
            requires_grad=True,
            device=self.device,
        )
        self.target_entropy = (
            config.target_entropy if config.target_entropy is not None else -float(sizes.action)
        )
        self.actor_optimiser = torch.optim.Adam(self.actor.parameters(), lr=config.actor_lr, fused=True)
        self.critic_optimiser = torch.optim.Adam(self.critics.parameters(), lr=config.critic_lr, fused=True)
        self.alpha_optimiser = torch.optim.Adam([self.log_alpha], lr=config.alpha_lr, fused=True)
        self.normaliser = ObservationNormaliser(sizes.observation, self.device)
        self.generator = torch.Generator().manual_seed(seed + 1)
        self.updates = 0
        self.q_min = -1.0 / (1.0 - config.gamma)

    @property
    def alpha(self) -> float:
        """The temperature the next update uses."""
        return (
            float(self.config.alpha)
            if self.config.alpha is not None
            else float(self.log_alpha.detach().exp())
        )

    def update(self, batch: Batch) -> dict[str, float]:
        """One gradient step of critic, actor and temperature; returns losses and statistics."""
        config = self.config
        batch = batch.to(self.device)
        state = self.normaliser.normalise(batch.state)
        next_state = self.normaliser.normalise(batch.next_state)
        alpha = self.alpha
        instructions = Instructions(batch.instruction)
        count = len(self.critics.members)
        targets = self.target_members()
        encoders = [self.actor.language]
        encoders += [network.language for network in (*self.critics.members, *targets)]
        languages = self._encode(encoders, instructions)
        language, critic_languages, target_languages = (
            languages[0],
            languages[1 : 1 + count],
            languages[1 + count :],
        )
        with torch.no_grad():
            next_action, next_log_prob = squashed_sample(
                *self.actor.distribution_from(next_state, language.detach()), self.generator
            )
            next_q = values_of(targets, next_state, next_action, target_languages).min(dim=0).values
            discount = config.gamma if batch.discount is None else batch.discount
            target = batch.reward + discount * (1.0 - batch.terminated) * (next_q - alpha * next_log_prob)
            if config.clip_target:
                target = target.clamp(self.q_min, 0.0)
        mean, log_std = self.actor.distribution_from(state, language)
        action, log_prob = squashed_sample(mean, log_std, self.generator)
        critics = list(self.critics.members)
        state_parts = [
            critic.state_part(state, critic_language)
            for critic, critic_language in zip(critics, critic_languages, strict=True)
        ]
        # before the data path reuses the state parts
        q_pi = policy_value(critics, state_parts, action, "mean" if config.ensemble else "min")
        q_data = torch.stack(
            [
                critic.q_from(state_part, batch.action, last_use=True)
                for critic, state_part in zip(critics, state_parts, strict=True)
            ]
        )
        critic_loss = F.mse_loss(q_data, target.expand_as(q_data), reduction="none").mean(dim=1).sum()
        actor_loss = (alpha * log_prob - q_pi).mean()
        if config.bc_normalise:
            actor_loss = actor_loss / q_pi.detach().abs().mean().clamp_min(1e-6)
        bc_loss = torch.zeros((), device=self.device)
        if config.bc_weight > 0:
            bc_loss = cloning_loss(torch.tanh(mean), batch.action, batch.cloned)
            actor_loss = actor_loss + config.bc_weight * bc_loss
        alpha_loss = torch.zeros((), device=self.device)
        optimisers = [self.critic_optimiser, self.actor_optimiser]
        if config.alpha is None:
            alpha_loss = -(self.log_alpha * (log_prob.detach() + self.target_entropy)).mean()
            optimisers.append(self.alpha_optimiser)
        for optimiser in optimisers:
            optimiser.zero_grad(set_to_none=True)
        # The three losses share no parameters (the actor's path through the critics is frozen), so one
        # backward pass gives each optimiser exactly its own loss's gradient.
        (critic_loss + actor_loss + alpha_loss).backward()
        for optimiser in optimisers:
            optimiser.step()

        self.updates += 1
        if self.updates % config.target_every == 0:
            self.soft_update()
        return {
            "critic_loss": float(critic_loss.detach()),
            "actor_loss": float(actor_loss.detach()),
            "alpha_loss": float(alpha_loss.detach()),
            "bc_loss": float(bc_loss.detach()),
            "alpha": alpha,
            "q": float(q_data[0].mean().detach()),
            "entropy": float(-log_prob.mean().detach()),
        }

    def target_members(self) -> list[Critic]:
        """The target critics this update's Bellman target takes its minimum over: all of them, or
        with an ensemble ``target_critics`` of them drawn without replacement from the agent's
        generator (so the draw is part of the seeded, resumable state)."""
        members = list(self.targets.members)
        if not self.config.ensemble:
            return members
        chosen = torch.randperm(len(members), generator=self.generator)[: self.config.target_critics]
        return [members[int(index)] for index in chosen]  # the minimum does not depend on their order

    @torch.no_grad()
    def soft_update(self) -> None:
        """target <- target + tau (online - target), in one pass over the parameters."""
        torch._foreach_lerp_(self._target_parameters, self._online_parameters, self.config.tau)
