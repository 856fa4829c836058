"""The HIPSS seq2seq network (docs/relabelling.md): a GRU encoder over states, a GRU decoder over words.

Fixes over the reference model: the decoder starts from a dedicated start token in training and at
inference alike; padded steps of the state sequence are masked by packing; padded target words are
ignored by the loss. Observations are normalised with statistics of the training set, stored with the
weights.
"""

from __future__ import annotations

from dataclasses import asdict, dataclass

import torch
from torch import nn
from torch.nn.utils.rnn import pack_padded_sequence

from lanro.env.language import INSTRUCTION_LENGTH

STD_FLOOR = 0.01
NORMALISED_CLIP = 20.0


@dataclass(frozen=True)
class HipssArchitecture:
    """Sizes that fix the network's weights."""

    observation_size: int
    vocabulary_size: int
    instruction_length: int = INSTRUCTION_LENGTH
    hidden: int = 128
    layers: int = 2
    word_embedding: int = 32

    def as_dict(self) -> dict:
        """JSON-ready sizes."""
        return asdict(self)


class HipssModel(nn.Module):
    """Encoder: Linear(obs -> hidden) + ReLU per step, then a GRU; its final hidden state starts the
    decoder GRU, which reads the previous word (the start token first) and emits word logits."""

    def __init__(self, architecture: HipssArchitecture) -> None:
        super().__init__()
        a = architecture
        self.architecture = a
        self.start_token = a.vocabulary_size  # one extra embedding row, never emitted
        self.register_buffer("obs_mean", torch.zeros(a.observation_size))
        self.register_buffer("obs_std", torch.ones(a.observation_size))
        self.state_features = nn.Sequential(nn.Linear(a.observation_size, a.hidden), nn.ReLU())
        self.encoder = nn.GRU(a.hidden, a.hidden, num_layers=a.layers, batch_first=True)
        self.words = nn.Embedding(a.vocabulary_size + 1, a.word_embedding)
        self.decoder = nn.GRU(a.word_embedding, a.hidden, num_layers=a.layers, batch_first=True)
        self.head = nn.Linear(a.hidden, a.vocabulary_size)

    def set_normaliser(self, mean: torch.Tensor, std: torch.Tensor) -> None:
        """Store the observation statistics (std floored at 0.01)."""
        self.obs_mean.copy_(mean)
        self.obs_std.copy_(std.clamp_min(STD_FLOOR))

    def encode(self, states: torch.Tensor, lengths: torch.Tensor) -> torch.Tensor:
        """(layers, B, hidden) final encoder state of each sequence; steps past ``lengths`` are ignored."""
        normalised = ((states - self.obs_mean) / self.obs_std).clamp(-NORMALISED_CLIP, NORMALISED_CLIP)
        packed = pack_padded_sequence(
            self.state_features(normalised), lengths.cpu(), batch_first=True, enforce_sorted=False
        )
        _, hidden = self.encoder(packed)
        return hidden

    def forward(self, states: torch.Tensor, lengths: torch.Tensor, targets: torch.Tensor) -> torch.Tensor:
        """Teacher-forced word logits (B, L, |V|): word j is predicted from the start token and the
        true words before j."""
        hidden = self.encode(states, lengths)
        start = torch.full_like(targets[:, :1], self.start_token)
        inputs = torch.cat([start, targets[:, :-1]], dim=1)
        outputs, _ = self.decoder(self.words(inputs), hidden)
        return self.head(outputs)

    @torch.no_grad()
    def greedy(
        self, states: torch.Tensor, lengths: torch.Tensor, allowed: torch.Tensor | None = None
    ) -> torch.Tensor:
        """Free-running greedy decoding: (B, L) int64 tokens, each word fed back as the next input.

        ``allowed`` (L, |V|) bool restricts each slot to its valid words (see ``grammar.slot_mask``).
        """
        hidden = self.encode(states, lengths)
        batch = states.shape[0]
        word = torch.full((batch, 1), self.start_token, dtype=torch.long, device=states.device)
        tokens = []
        for slot in range(self.architecture.instruction_length):
            output, hidden = self.decoder(self.words(word), hidden)
            logits = self.head(output[:, 0])
            if allowed is not None:
                logits = logits.masked_fill(~allowed[slot], float("-inf"))
            word = logits.argmax(dim=1, keepdim=True)
            tokens.append(word)
        return torch.cat(tokens, dim=1)
