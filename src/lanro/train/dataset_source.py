"""Batches for the offline trainer from one or more datasets, read through ``lanro.datasets``."""

from __future__ import annotations

import numpy as np

from lanro.agent.batch import Batch
from lanro.datasets.errors import DatasetError
from lanro.datasets.provenance import Environment, check_compatible, check_current, check_disjoint
from lanro.datasets.reader import LanroDataset


def check_trainable_together(datasets: list[LanroDataset]) -> None:
    """Raise DatasetError naming the first property on which the datasets differ, or when their
    observations are not those of the environment the policy will be evaluated in."""
    if not datasets:
        raise DatasetError("give at least one --dataset")
    check_compatible(datasets, "train on")
    check_disjoint(datasets, "train on")
    check_current(datasets[0], "--dataset")


class DatasetSource:
    """Every transition of the datasets as flat arrays. ``terminated`` comes from ``next.done`` only: a
    50-step truncation is not a termination, so its next state is bootstrapped."""

    def __init__(self, datasets: list[LanroDataset]) -> None:
        check_trainable_together(datasets)
        parts = [d.transitions() for d in datasets]
        self.datasets = datasets
        self.state = np.concatenate([p["state"] for p in parts])
        self.next_state = np.concatenate([p["next_state"] for p in parts])
        self.action = np.concatenate([p["action"] for p in parts])
        self.reward = np.concatenate([p["reward"] for p in parts])
        self.terminated = np.concatenate([p["terminated"] for p in parts]).astype(np.float32)
        self.instruction = np.concatenate([p["instruction"] for p in parts])
        self.method = np.concatenate([p["method"] for p in parts])
        self.relabelled = np.flatnonzero(self.method != 0)
        self.original = np.flatnonzero(self.method == 0)
        # per transition: 1.0 where it belongs to an episode that achieves its own instruction
        self.achieving = np.concatenate([achieving_transitions(p) for p in parts]).astype(np.float32)

    def __len__(self) -> int:
        return len(self.reward)

    @property
    def environment(self) -> Environment:
        """The environment of the episodes (the datasets' are compatible, the first one's settings)."""
        return self.datasets[0].environment

    def sample(
        self,
        batch_size: int,
        rng: np.random.Generator,
        relabel_ratio: float | None = None,
        clone_achieving: bool = False,
    ) -> Batch:
        """Uniform transitions; with ``relabel_ratio`` exactly that share comes from relabelled ones. With
        ``clone_achieving`` the batch marks the transitions of episodes that achieve their instruction
        as the ones behaviour cloning imitates (``Batch.cloned``)."""
        if relabel_ratio is None or not len(self.relabelled):
            index = rng.integers(0, len(self), size=batch_size)
        else:
            count = round(batch_size * relabel_ratio)
            index = np.concatenate(
                [
                    self.original[rng.integers(0, len(self.original), size=batch_size - count)],
                    self.relabelled[rng.integers(0, len(self.relabelled), size=count)],
                ]
            )
        return Batch.from_numpy(
            self.state[index],
            self.instruction[index],
            self.action[index],
            self.reward[index],
            self.next_state[index],
            self.terminated[index],
            cloned=self.achieving[index] if clone_achieving else None,
        )


def achieving_transitions(part: dict[str, np.ndarray]) -> np.ndarray:
    """bool per transition of one dataset (:meth:`LanroDataset.transitions`): whether its episode
    achieves the episode's instruction at some step. A relabelled transition always does: its
    instruction is what its source episode achieved (docs/relabelling.md)."""
    episode, success = part["episode"], part["success"].astype(bool)
    achieved = np.zeros(int(episode.max()) + 1 if len(episode) else 0, dtype=bool)
    np.logical_or.at(achieved, episode, success)
    return achieved[episode] | (part["method"] != 0)
