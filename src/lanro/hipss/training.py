"""Train HIPSS on the successful episodes of a dataset (docs/relabelling.md), measuring free-running accuracy.

Deterministic given the seed: weights are initialised under a forked torch RNG, batches are shuffled by
a numpy generator, and the best epoch is chosen by held-out meaning accuracy (ties: exact match, then
the earlier epoch). Training stops after ``epochs`` or when held-out accuracy has not improved for
``patience`` epochs.
"""

from __future__ import annotations

import copy
import time
from collections.abc import Callable
from dataclasses import asdict, dataclass, field

import numpy as np
import torch
from torch import nn

from lanro.datasets.reader import LanroDataset
from lanro.devices import resolve_device
from lanro.env.language import PAD_TOKEN, Language
from lanro.env.layout import ObservationLayout
from lanro.hipss.augment import SymmetryAugmenter
from lanro.hipss.grammar import slot_mask
from lanro.hipss.metrics import instruction_metrics
from lanro.hipss.model import HipssArchitecture, HipssModel
from lanro.hipss.sequences import SequenceBatcher, Sequences, split, success_sequences
from lanro.threads import torch_threads

PREDICT_BATCH = 512
MIN_SEQUENCES = 10


@dataclass(frozen=True)
class HipssTrainConfig:
    """Training hyperparameters (docs/relabelling.md: Adam, batch 32, clip 1.0, 1 in 5 held out)."""

    epochs: int = 150
    patience: int = 40
    batch_size: int = 32
    learning_rate: float = (
        1e-3  # the paper says 3e-4; 1e-3 learns faster and better here (docs/relabelling.md)
    )
    grad_clip: float = 1.0
    validation_ratio: float = 0.2
    hidden: int = 128
    seed: int = 0
    threads: int = 1  # a small GRU at batch 32 runs fastest on one thread; more threads spin-wait
    augment: bool = True  # object-order and colour-renaming symmetries (see augment.py)
    device: str = "cpu"  # where the model trains (lanro.devices); not a result-changing setting

    def as_dict(self) -> dict:
        """JSON-ready parameters."""
        return asdict(self)


@dataclass
class TrainedHipss:
    """The selected model and what training measured."""

    model: HipssModel
    language: Language
    validation: dict[str, float]
    best_epoch: int
    epochs_run: int
    seconds: float
    train_episodes: int
    validation_episodes: int
    history: list[dict] = field(default_factory=list)


def predict(
    model: HipssModel,
    batcher: SequenceBatcher,
    sequences: Sequences,
    language: Language,
    batch_size: int = PREDICT_BATCH,
) -> np.ndarray:
    """(N, 4) greedy, free-running predictions, restricted to valid instructions of the mode."""
    device = model.obs_mean.device
    allowed = torch.from_numpy(slot_mask(language)).to(device)
    model.eval()
    out = np.zeros((len(sequences), model.architecture.instruction_length), dtype=np.int64)
    for start in range(0, len(sequences), batch_size):
        indices = np.arange(start, min(start + batch_size, len(sequences)))
        states, lengths = batcher.batch(sequences, indices)
        out[indices] = model.greedy(states.to(device), lengths, allowed).cpu().numpy()
    return out


def train_hipss(
    dataset: LanroDataset,
    config: HipssTrainConfig,
    on_epoch: Callable[[dict], None] | None = None,
) -> TrainedHipss:
    """Train on ``dataset``'s successful episodes; raise ValueError when there are too few of them."""
    sequences = success_sequences(dataset)
    if len(sequences) < MIN_SEQUENCES:
        raise ValueError(
            f"{dataset.path} has {len(sequences)} successful episodes; HIPSS needs at least {MIN_SEQUENCES} "
            "(collect more episodes, or with a better policy such as noisy-expert)"
        )
    train_index, validation_index = split(len(sequences), config.validation_ratio, config.seed)
    return train_on_sequences(
        SequenceBatcher(dataset),
        sequences.subset(train_index),
        sequences.subset(validation_index),
        dataset.language(),
        dataset.layout(),
        config,
        on_epoch,
    )


def train_on_sequences(
    batcher: SequenceBatcher,
    train: Sequences,
    validation: Sequences,
    language: Language,
    layout: ObservationLayout,
    config: HipssTrainConfig,
    on_epoch: Callable[[dict], None] | None = None,
    model: HipssModel | None = None,
) -> TrainedHipss:
    """Train on given sequences (from a dataset or a replay buffer); ``model`` continues training an
    existing network (its normaliser kept) instead of a fresh one."""
    architecture = HipssArchitecture(
        observation_size=layout.size,
        vocabulary_size=language.size,
        instruction_length=train.targets.shape[1],
        hidden=config.hidden,
    )
    rng = np.random.default_rng([config.seed, 0x41])
    augmenter = SymmetryAugmenter(layout, language) if config.augment else None
    loss_fn = nn.CrossEntropyLoss(ignore_index=PAD_TOKEN)
    started = time.perf_counter()
    with torch_threads(config.threads), torch.random.fork_rng(devices=[]):
        torch.manual_seed(config.seed)
        if model is None:
            model = HipssModel(architecture)
            model.set_normaliser(*batcher.observation_statistics(train))
        device = resolve_device(config.device)
        model.to(device)
        optimiser = torch.optim.Adam(model.parameters(), lr=config.learning_rate)
        best: tuple[float, float] = (-1.0, -1.0)
        best_state, best_metrics, best_epoch = None, {}, 0
        history: list[dict] = []
        for epoch in range(1, config.epochs + 1):
            model.train()
            order = rng.permutation(len(train))
            losses = []
            for start in range(0, len(order), config.batch_size):
                indices = order[start : start + config.batch_size]
                states, lengths = batcher.batch(train, indices)
                targets = torch.from_numpy(train.targets[indices])
                if augmenter is not None:
                    augmented, augmented_targets = augmenter(states.numpy(), train.targets[indices], rng)
                    states, targets = torch.from_numpy(augmented), torch.from_numpy(augmented_targets)
                logits = model(states.to(device), lengths, targets.to(device))
                loss = loss_fn(logits.reshape(-1, logits.shape[-1]), targets.to(device).reshape(-1))
                optimiser.zero_grad()
                loss.backward()
                nn.utils.clip_grad_norm_(model.parameters(), config.grad_clip)
                optimiser.step()
                losses.append(loss.item())
            metrics = instruction_metrics(
                predict(model, batcher, validation, language), validation.targets, language
            )
            row = {
                "epoch": epoch,
                "loss": float(np.mean(losses)),
                **{f"val_{k}": v for k, v in metrics.items()},
            }
            history.append(row)
            if on_epoch is not None:
                on_epoch(row)
            score = (metrics["meaning"], metrics["exact"])
            if score > best:
                best, best_state, best_metrics, best_epoch = (
                    score,
                    copy.deepcopy(model.state_dict()),
                    metrics,
                    epoch,
                )
            elif epoch - best_epoch >= config.patience:
                break
        model.load_state_dict(best_state)
    model.eval()
    return TrainedHipss(
        model=model,
        language=language,
        validation=best_metrics,
        best_epoch=best_epoch,
        epochs_run=len(history),
        seconds=time.perf_counter() - started,
        train_episodes=len(train),
        validation_episodes=len(validation),
        history=history,
    )
