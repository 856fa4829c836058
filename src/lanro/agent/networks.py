"""The LCSAC networks (docs/training.md): a language encoder, a tanh-Gaussian actor and a Q critic.

Observations reaching these modules are already normalised (see ``normaliser.py``).
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import torch
import torch.nn.functional as F
from torch import nn

from lanro.agent.grouped_gru import grouped_gru
from lanro.agent.squashed_gaussian import squashed_sample

LOG_STD_MIN, LOG_STD_MAX = -20.0, 2.0
OBS_FEATURES, LANGUAGE_FEATURES, HIDDEN = 128, 32, 256


class Instructions:
    """A batch of instruction tokens, deduplicated once: ``unique`` (U, L) rows and ``inverse`` (B,)
    such that ``unique[inverse]`` is the batch. Every language encoder of an update shares it."""

    def __init__(self, tokens: torch.Tensor) -> None:
        tokens = tokens.to(torch.int64)
        base = int(tokens.max()) + 1 if tokens.numel() else 1
        powers = base ** torch.arange(tokens.shape[1], dtype=torch.int64, device=tokens.device)
        codes = tokens @ powers  # exact: one integer per distinct row (vocabularies are small)
        unique_codes, self.inverse = torch.unique(codes, return_inverse=True)
        first = torch.full((len(unique_codes),), len(codes), dtype=torch.int64, device=tokens.device)
        first.scatter_reduce_(0, self.inverse, torch.arange(len(codes), device=tokens.device), reduce="amin")
        self.unique = tokens[first]


@dataclass(frozen=True)
class LanguageFeatures:
    """Language features of a deduplicated batch: ``unique`` (U, 32), one row per distinct instruction,
    and ``inverse`` (B,) mapping each batch row to its instruction. They stay per instruction: the
    layers that take them compute their language block once per instruction (:func:`joint_linear`)."""

    unique: torch.Tensor
    inverse: torch.Tensor

    def rows(self) -> torch.Tensor:
        """(B, 32) features, one row per batch row."""
        return self.unique[self.inverse]

    def detach(self) -> LanguageFeatures:
        """The same features without gradient."""
        return LanguageFeatures(self.unique.detach(), self.inverse)


def joint_linear(layer: nn.Linear, features: torch.Tensor, language: LanguageFeatures) -> torch.Tensor:
    """``layer`` applied to the concatenation [features, language rows], without building it.

    The weight's language columns (and the bias) act once per distinct instruction, and the result is
    gathered to the batch rows as the starting value of the feature block's matrix product: the same
    function as ``layer(torch.cat([features, language.rows()], 1))`` with fewer multiply-adds and no
    (B, 160) copy; the product accumulates in place into the gathered rows.
    """
    weight, bias = layer.weight, layer.bias
    width = features.shape[1]
    per_instruction = F.linear(language.unique, weight[:, width:], bias)
    return per_instruction.index_select(0, language.inverse).addmm_(features, weight[:, :width].t())


def padded(tokens: torch.Tensor) -> bool:
    """Whether any instruction of (U, L) ``tokens`` ends in padding (token 0)."""
    return bool((tokens == 0).any())


def last_words(tokens: torch.Tensor) -> torch.Tensor:
    """(U,) position of each instruction's last word in (U, L) ``tokens`` (padding comes at the end)."""
    return (tokens != 0).sum(dim=1).clamp_min(1) - 1


def at_last_word(outputs: torch.Tensor, tokens: torch.Tensor) -> torch.Tensor:
    """GRU outputs (..., U, L, H) at each instruction's last word (padding comes at the end): (..., U, H)."""
    last = last_words(tokens).view(-1, 1, 1)
    index = last.expand(*outputs.shape[:-3], -1, 1, outputs.shape[-1])
    return outputs.gather(-2, index).squeeze(-2)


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

    def forward(self, instructions: Instructions) -> LanguageFeatures:
        """Features of a deduplicated instruction batch."""
        return LanguageFeatures(self.encode(instructions.unique), instructions.inverse)

    def encode(self, tokens: torch.Tensor) -> torch.Tensor:
        """Features of every row of ``tokens``, computed row by row (no deduplication)."""
        if self.one_hot:
            words = F.one_hot(tokens, self.vocabulary_size).float()
        else:
            words = self.embedding(tokens)
        outputs, last = self.gru(words)
        if padded(tokens):
            return at_last_word(outputs, tokens)
        return last[0]


def encode_together(encoders: list[LanguageEncoder], instructions: Instructions) -> list[LanguageFeatures]:
    """Features of ``instructions`` from each encoder, computed as one grouped GRU.

    The encoders' weights are stacked so that every GRU step is one batched matrix product for all of
    them, with a hand-written backward pass (:func:`lanro.agent.grouped_gru.grouped_gru`): the same
    function as calling each encoder (PyTorch's GRU equations, gate order r, z, n), with a fraction of
    the operations. Gradients reach each encoder's own parameters through the stacking; features of
    encoders that take no gradient (target critics) come out detached.
    """
    first = encoders[0]
    if any(e.one_hot != first.one_hot or e.vocabulary_size != first.vocabulary_size for e in encoders):
        raise ValueError("encode_together needs encoders of one kind and vocabulary")
    tokens = instructions.unique
    if first.one_hot:  # a one-hot word selects its column of the input weights
        table = torch.eye(first.vocabulary_size, device=tokens.device).expand(len(encoders), -1, -1)
    else:
        table = torch.stack([e.embedding.weight for e in encoders])
    grus = [e.gru for e in encoders]
    features = grouped_gru(
        table,
        torch.stack([g.weight_ih_l0 for g in grus]),
        torch.stack([g.weight_hh_l0 for g in grus]),
        torch.stack([g.bias_ih_l0 for g in grus]),
        torch.stack([g.bias_hh_l0 for g in grus]),
        tokens,
        last_words(tokens) if padded(tokens) else None,
    )
    return [
        LanguageFeatures(
            feature if any(p.requires_grad for p in encoder.parameters()) else feature.detach(),
            instructions.inverse,
        )
        for feature, encoder in zip(features, encoders, strict=True)
    ]


def encode_each(encoders: list[LanguageEncoder], instructions: Instructions) -> list[LanguageFeatures]:
    """:func:`encode_together` in plain autograd: each encoder's own ``nn.GRU`` (features of encoders
    that take no gradient come out detached)."""
    features = []
    for encoder in encoders:
        if any(p.requires_grad for p in encoder.parameters()):
            features.append(encoder(instructions))
        else:
            with torch.no_grad():
                features.append(encoder(instructions))
    return features


def deeper_layers(hidden_layers: int) -> nn.ModuleList:
    """The Linear(256 -> 256) layers after the first joint hidden layer (``hidden_layers`` - 1 of them;
    the paper's networks have none)."""
    if hidden_layers < 1:
        raise ValueError(f"--hidden-layers must be at least 1, got {hidden_layers}")
    return nn.ModuleList(nn.Linear(HIDDEN, HIDDEN) for _ in range(hidden_layers - 1))


def hidden_layers_of(state: dict) -> int:
    """How many hidden layers the network whose ``state_dict`` this is has."""
    return 1 + len({key.split(".")[1] for key in state if key.startswith("deeper.")})


class LanguageGate(nn.Module):
    """The instruction scaling each observation feature: ``features * 2 sigmoid(W g + b)`` with
    ``W`` (128, 32), so the words decide which features of the scene count, instead of only adding to
    them (the gated-attention idea of instruction-following agents). ``W`` and ``b`` start at zero:
    every gate is 1, the network computes what it would without the gate, and making the gate draws no
    random numbers, so every other layer keeps its initial weights. Computed once per distinct
    instruction."""

    def __init__(self) -> None:
        super().__init__()
        self.weight = nn.Parameter(torch.zeros(OBS_FEATURES, LANGUAGE_FEATURES))
        self.bias = nn.Parameter(torch.zeros(OBS_FEATURES))

    def gates(self, language: torch.Tensor) -> torch.Tensor:
        """(U, 128) gates in (0, 2) of (U, 32) language features."""
        return 2.0 * torch.sigmoid(F.linear(language, self.weight, self.bias))

    def forward(self, features: torch.Tensor, language: LanguageFeatures) -> torch.Tensor:
        """(B, 128) gated observation features."""
        return features * self.gates(language.unique).index_select(0, language.inverse)


def language_gated(state: dict) -> bool:
    """Whether the network whose ``state_dict`` this is gates its observation features by language."""
    return any(key.startswith("gate.") for key in state)


def observation_features(
    network: Actor | Critic, obs: torch.Tensor, language: LanguageFeatures
) -> torch.Tensor:
    """``network``'s observation features, gated by the language where it has a gate."""
    features = network.observation(obs)
    return features if network.gate is None else network.gate(features, language)


class Actor(nn.Module):
    """pi(a | o, g): obs features Linear(obs -> 128) + ReLU and language features (32), then
    Linear(160 -> 256) + ReLU (and ``hidden_layers`` - 1 more Linear(256 -> 256) + ReLU) -> mean and
    log-std heads; a tanh-squashed Gaussian."""

    def __init__(
        self,
        observation_size: int,
        action_size: int,
        vocabulary_size: int,
        one_hot: bool = False,
        hidden_layers: int = 1,
        gated: bool = False,
    ):
        super().__init__()
        fan_in = OBS_FEATURES + LANGUAGE_FEATURES
        self.language = LanguageEncoder(vocabulary_size, one_hot)
        self.observation = nn.Sequential(nn.Linear(observation_size, OBS_FEATURES), nn.ReLU(inplace=True))
        self.trunk = nn.Linear(fan_in, HIDDEN)
        self.deeper = deeper_layers(hidden_layers)
        self.heads = nn.Linear(HIDDEN, 2 * action_size)  # the mean and log-std heads side by side
        self.gate = LanguageGate() if gated else None

    def distribution(self, obs: torch.Tensor, tokens: Instructions) -> tuple[torch.Tensor, torch.Tensor]:
        """Mean and log-std (clamped to [-20, 2]) of the pre-squash Gaussian."""
        return self.distribution_from(obs, self.language(tokens))

    def distribution_from(
        self, obs: torch.Tensor, language: LanguageFeatures
    ) -> tuple[torch.Tensor, torch.Tensor]:
        """:meth:`distribution` from already encoded language features."""
        features = torch.relu_(joint_linear(self.trunk, observation_features(self, obs, language), language))
        for layer in self.deeper:
            features = torch.relu_(layer(features))
        mean, log_std = self.heads(features).chunk(2, dim=1)
        return mean, log_std.clamp(LOG_STD_MIN, LOG_STD_MAX)

    def sample(
        self, obs: torch.Tensor, tokens: Instructions, generator: torch.Generator | None = None
    ) -> tuple[torch.Tensor, torch.Tensor]:
        """A reparameterised squashed action in [-1, 1] and its log-probability (B,)."""
        return squashed_sample(*self.distribution(obs, tokens), generator)

    def deterministic(self, obs: torch.Tensor, tokens: Instructions) -> torch.Tensor:
        """tanh of the mean: the evaluation action."""
        return torch.tanh(self.distribution(obs, tokens)[0])


class Critic(nn.Module):
    """Q(o, a, g): obs features Linear(obs -> 128) + ReLU, action features Linear(A -> 128) + ReLU and its
    own language encoder (32), then Linear(288 -> 256) + ReLU -> Linear(256 -> 1).

    The 288 -> 256 layer is held as two blocks of its weight: ``head_state`` on [obs features, language]
    (160 columns, with the bias) and ``head_action`` on the action features (128 columns). Their sum is
    the layer on the concatenation, initialised as one 288-wide layer. The split lets the SAC update
    compute the state block once and reuse it for the data action (:meth:`q_from`) and for the policy's
    action (``lanro.agent.policy_value``).
    """

    def __init__(
        self,
        observation_size: int,
        action_size: int,
        vocabulary_size: int,
        one_hot: bool = False,
        hidden_layers: int = 1,
        gated: bool = False,
    ):
        super().__init__()
        self.language = LanguageEncoder(vocabulary_size, one_hot)
        self.observation = nn.Sequential(nn.Linear(observation_size, OBS_FEATURES), nn.ReLU(inplace=True))
        self.action = nn.Linear(action_size, OBS_FEATURES)
        self.head_state = nn.Linear(OBS_FEATURES + LANGUAGE_FEATURES, HIDDEN)
        self.head_action = nn.Linear(OBS_FEATURES, HIDDEN, bias=False)
        self.out = nn.Linear(HIDDEN, 1)
        bound = 1.0 / math.sqrt(2 * OBS_FEATURES + LANGUAGE_FEATURES)  # nn.Linear's init for 288 inputs
        for parameter in (self.head_state.weight, self.head_state.bias, self.head_action.weight):
            nn.init.uniform_(parameter, -bound, bound)
        self.deeper = deeper_layers(hidden_layers)  # made last: the paper's layers keep their init
        self.gate = LanguageGate() if gated else None

    def forward(self, obs: torch.Tensor, action: torch.Tensor, tokens: Instructions) -> torch.Tensor:
        """(B,) Q values."""
        return self.q_from(self.state_part(obs, self.language(tokens)), action, last_use=True)

    def state_part(self, obs: torch.Tensor, language: LanguageFeatures) -> torch.Tensor:
        """(B, 256) pre-activation of the hidden layer without its action block (bias included), from
        observations and this critic's language features."""
        return joint_linear(self.head_state, observation_features(self, obs, language), language)

    def q_from(self, state_part: torch.Tensor, action: torch.Tensor, last_use: bool = False) -> torch.Tensor:
        """(B,) Q values from :meth:`state_part` and actions. ``last_use``: ``state_part`` is not needed
        afterwards, so the hidden layer is computed in its memory."""
        return self.value_from(self.hidden_from(state_part, action, last_use)[1])

    def hidden_from(
        self, state_part: torch.Tensor, action: torch.Tensor, last_use: bool = False
    ) -> tuple[torch.Tensor, torch.Tensor]:
        """Action features (B, 128) and hidden layer (B, 256), after their ReLUs, from :meth:`state_part`
        and actions (``last_use`` as in :meth:`q_from`)."""
        features = torch.relu_(F.linear(action, self.action.weight, self.action.bias))
        if last_use:
            hidden = torch.relu_(state_part.addmm_(features, self.head_action.weight.t()))
        else:
            hidden = torch.relu_(torch.addmm(state_part, features, self.head_action.weight.t()))
        return features, hidden

    def value_from(self, hidden: torch.Tensor) -> torch.Tensor:
        """(B,) Q values from the (first) hidden layer, through the deeper layers if any."""
        for layer in self.deeper:
            hidden = torch.relu_(layer(hidden))
        return F.linear(hidden, self.out.weight, self.out.bias).squeeze(1)


class Critics(nn.Module):
    """``count`` independent critics evaluated on the same inputs: (count, B) Q values."""

    def __init__(
        self,
        observation_size: int,
        action_size: int,
        vocabulary_size: int,
        one_hot: bool = False,
        count: int = 2,
        hidden_layers: int = 1,
        gated: bool = False,
    ):
        super().__init__()
        self.members = nn.ModuleList(
            Critic(observation_size, action_size, vocabulary_size, one_hot, hidden_layers, gated)
            for _ in range(count)
        )

    def forward(self, obs: torch.Tensor, action: torch.Tensor, tokens: Instructions) -> torch.Tensor:
        """(count, B) Q values."""
        return self.from_language(obs, action, [critic.language(tokens) for critic in self.members])

    def from_language(self, obs: torch.Tensor, action: torch.Tensor, languages: list[LanguageFeatures]):
        """(count, B) Q values from each member's already encoded language features."""
        return values_of(list(self.members), obs, action, languages)


def values_of(
    critics: list[Critic], obs: torch.Tensor, action: torch.Tensor, languages: list[LanguageFeatures]
) -> torch.Tensor:
    """(len(critics), B) Q values of ``critics`` (all of a :class:`Critics` or a subset of its members)
    from each one's already encoded language features."""
    return torch.stack(
        [
            critic.q_from(critic.state_part(obs, language), action, last_use=True)
            for critic, language in zip(critics, languages, strict=True)
        ]
    )
