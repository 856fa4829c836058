"""State sequences for HIPSS, cut from a dataset's columns.

A sequence ending at transition ``t`` is the observations ``o_0 .. o_t`` followed by ``o_{t+1}`` (the
stored next state of transition ``t``): the state in which the goal, or the wrong object, was touched.
Training sequences end at the first success of a successful episode and are labelled with the
episode's instruction; relabelling sequences end at the first wrong-object contact, which the
environment reports, so the expert's words are never needed.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
import torch

from lanro.datasets import schema as s
from lanro.datasets.episode import NO_STEP
from lanro.datasets.reader import LanroDataset


@dataclass(frozen=True)
class Sequences:
    """N sequences of one dataset: source episode, last transition, and target tokens."""

    episodes: np.ndarray  # (N,) int64 episode index in the dataset
    ends: np.ndarray  # (N,) int64 step t of the last transition
    targets: np.ndarray  # (N, 4) int64; for contact sequences the expert's words when recorded, else 0

    def __len__(self) -> int:
        return len(self.episodes)

    def subset(self, indices: np.ndarray) -> Sequences:
        """The sequences at ``indices``."""
        return Sequences(self.episodes[indices], self.ends[indices], self.targets[indices])


def _first_step(flags: np.ndarray, episode: np.ndarray, step: np.ndarray, num_episodes: int) -> np.ndarray:
    first = np.full(num_episodes, NO_STEP, dtype=np.int64)
    hits = np.flatnonzero(flags)
    episodes, positions = np.unique(episode[hits], return_index=True)
    first[episodes] = step[hits[positions]]
    return first


def _original(dataset: LanroDataset) -> np.ndarray:
    return dataset.episodes["method"] == s.ORIGINAL


def success_sequences(dataset: LanroDataset) -> Sequences:
    """One sequence per original episode that succeeds at some step, ending at its first success."""
    first = _first_step(
        dataset.column(s.SUCCESS),
        dataset.column(s.EPISODE_INDEX),
        dataset.column(s.FRAME_INDEX),
        dataset.num_episodes,
    )
    episodes = np.flatnonzero((first != NO_STEP) & _original(dataset))
    starts = dataset.episode_bounds[episodes]
    targets = dataset.column(s.INSTRUCTION)[starts]
    return Sequences(episodes.astype(np.int64), first[episodes], targets.astype(np.int64))


def contact_sequences(dataset: LanroDataset) -> Sequences:
    """One sequence per original episode with a wrong-object contact, ending at the first contact.

    Targets are the expert's hindsight words where the dataset recorded a signal at that step (for
    measuring), zeros elsewhere; the model never sees them.
    """
    steps = dataset.episodes["wrong_contact_step"]
    episodes = np.flatnonzero((steps != NO_STEP) & _original(dataset))
    ends = steps[episodes].astype(np.int64)
    frames = dataset.episode_bounds[episodes] + ends
    targets = dataset.column(s.HINDSIGHT_INSTRUCTION)[frames].astype(np.int64)
    targets[~dataset.column(s.HINDSIGHT)[frames]] = 0
    return Sequences(episodes.astype(np.int64), ends, targets)


def split(count: int, validation_ratio: float, seed: int) -> tuple[np.ndarray, np.ndarray]:
    """(train, validation) index arrays: a seeded shuffle, ``validation_ratio`` of it held out."""
    if not 0.0 < validation_ratio < 1.0:
        raise ValueError(f"validation ratio must be in (0, 1), got {validation_ratio}")
    order = np.random.default_rng([seed, 0x5A17]).permutation(count)
    held_out = max(1, round(count * validation_ratio))
    return np.sort(order[held_out:]), np.sort(order[:held_out])


class SequenceBatcher:
    """Pads sequences of one dataset into tensors, reading the state columns once."""

    def __init__(self, dataset: LanroDataset | None = None, *, arrays: tuple | None = None) -> None:
        if arrays is not None:  # (states, next_states, episode starts), e.g. from a replay buffer
            self.states, self.next_states, self.bounds = arrays
        else:
            self.states = dataset.column(s.STATE)
            self.next_states = dataset.column(s.NEXT_STATE)
            self.bounds = dataset.episode_bounds

    def observation_statistics(self, sequences: Sequences) -> tuple[torch.Tensor, torch.Tensor]:
        """Mean and std of every observation in ``sequences`` (for the model's normaliser)."""
        total = np.zeros(self.states.shape[1])
        square = np.zeros(self.states.shape[1])
        count = 0
        for episode, end in zip(sequences.episodes, sequences.ends, strict=True):
            start = self.bounds[episode]
            block = np.vstack([self.states[start : start + end + 1], self.next_states[start + end]])
            total += block.sum(axis=0)
            square += np.square(block.astype(np.float64)).sum(axis=0)
            count += len(block)
        mean = total / max(count, 1)
        std = np.sqrt(np.maximum(square / max(count, 1) - mean**2, 0.0))
        return torch.as_tensor(mean, dtype=torch.float32), torch.as_tensor(std, dtype=torch.float32)

    def batch(self, sequences: Sequences, indices: np.ndarray) -> tuple[torch.Tensor, torch.Tensor]:
        """(B, T_max, D) zero-padded states and (B,) lengths of the sequences at ``indices``."""
        ends = sequences.ends[indices]
        lengths = ends + 2
        out = np.zeros((len(indices), int(lengths.max()), self.states.shape[1]), dtype=np.float32)
        for row, (episode, end) in enumerate(zip(sequences.episodes[indices], ends, strict=True)):
            start = self.bounds[episode]
            out[row, : end + 1] = self.states[start : start + end + 1]
            out[row, end + 1] = self.next_states[start + end]
        return torch.from_numpy(out), torch.from_numpy(lengths)
