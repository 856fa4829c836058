"""HIPSS quality and prediction speed, per mode, on noisy-expert datasets collected with lanro-collect.

    .venv/bin/python benchmarks/hipss_quality.py [--modes default colorshape] [--episodes 2000]
        [--data-dir bench-data] [--workers 2]

For each mode: collect (or reuse) a training dataset of ``--episodes`` noisy-expert episodes with every
expert signal recorded, and an independent test dataset of 500 episodes with another seed. Train HIPSS
with the defaults of ``lanro-relabel`` (wall-clock time, 1 torch thread), then measure free-running,
greedy accuracy on
  1. the held-out fifth of the training dataset's successful episodes (what the gate uses),
  2. the test dataset's successful episodes (never seen), and
  3. every wrong-object contact of the test dataset against the expert's hindsight words (the real use:
     the model sees only the states up to the contact).
Then batched prediction speed (episodes/s) on the test dataset's contacts, 1 thread and 2 threads.
Targets (issue): meaning accuracy >= 0.95 in Default and >= 0.85 in ColorShape, training <= 10 minutes.
"""

from __future__ import annotations

import argparse
import time
from pathlib import Path

import numpy as np

from lanro.collect.collector import collect
from lanro.collect.config import CollectConfig
from lanro.datasets.errors import DatasetError
from lanro.datasets.reader import LanroDataset
from lanro.hipss.metrics import format_metrics, instruction_metrics
from lanro.hipss.sequences import SequenceBatcher, Sequences, contact_sequences, success_sequences
from lanro.hipss.training import HipssTrainConfig, predict, train_hipss
from lanro.threads import torch_threads

TEST_EPISODES = 500


def dataset(directory: Path, mode: str, episodes: int, seed: int, workers: int) -> LanroDataset:
    """Collect a noisy-expert dataset, or reuse one collected by an earlier run with the same arguments."""
    config = CollectConfig(mode=mode, episodes=episodes, policy="noisy-expert", seed=seed, hindsight_prob=1.0)
    path = directory / f"{mode}-noisy-{episodes}-seed{seed}"
    try:
        existing = LanroDataset(path)
        if existing.num_episodes == episodes:
            return existing
    except DatasetError:
        pass
    collect(config, path, workers=workers, overwrite=path.exists())
    return LanroDataset(path)


def measure(model, language, data: LanroDataset, sequences: Sequences) -> dict:
    """Free-running metrics of ``model`` on ``sequences`` of ``data``."""
    known = sequences.targets[:, 0] != 0
    sequences = sequences.subset(np.flatnonzero(known))
    predicted = predict(model, SequenceBatcher(data), sequences, language)
    return instruction_metrics(predicted, sequences.targets, language)


def prediction_speed(model, language, data: LanroDataset, threads: int, repeats: int = 3) -> float:
    """Episodes/s of batched prediction over every contact sequence of ``data`` (best of ``repeats``)."""
    sequences = contact_sequences(data)
    batcher = SequenceBatcher(data)
    best = float("inf")
    with torch_threads(threads):
        for _ in range(repeats):
            start = time.perf_counter()
            predict(model, batcher, sequences, language)
            best = min(best, time.perf_counter() - start)
    return len(sequences) / best


def main() -> None:
    """Run the benchmark and print one block per mode, then a summary table."""
    parser = argparse.ArgumentParser(
        description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter
    )
    parser.add_argument("--modes", nargs="+", default=["default", "colorshape"])
    parser.add_argument("--episodes", type=int, default=2000)
    parser.add_argument("--data-dir", type=Path, default=Path("bench-data"))
    parser.add_argument("--workers", type=int, default=2)
    args = parser.parse_args()
    rows = []
    for mode in args.modes:
        train_data = dataset(args.data_dir, mode, args.episodes, 0, args.workers)
        test_data = dataset(args.data_dir, mode, TEST_EPISODES, 1000, args.workers)
        config = HipssTrainConfig()
        trained = train_hipss(train_data, config)
        held_out = trained.validation
        unseen = measure(trained.model, trained.language, test_data, success_sequences(test_data))
        contacts = measure(trained.model, trained.language, test_data, contact_sequences(test_data))
        speeds = [prediction_speed(trained.model, trained.language, test_data, t) for t in (1, 2)]
        print(
            f"\n## {mode}: {trained.train_episodes} training sequences, {trained.seconds:.0f} s "
            f"(best epoch {trained.best_epoch} of {trained.epochs_run})"
        )
        print(f"  held out (gate)        {format_metrics(held_out)}")
        print(f"  unseen successes       {format_metrics(unseen)}")
        print(f"  unseen contacts/expert {format_metrics(contacts)}")
        print(
            f"  prediction             {speeds[0]:,.0f} episodes/s (1 thread), {speeds[1]:,.0f} (2 threads)"
        )
        rows.append((mode, trained, held_out, unseen, contacts, speeds))
    print(
        "\n| mode | train seqs | train time (s) | held-out meaning | unseen meaning | contacts vs expert "
        "meaning | exact | valid | predict ep/s (1 thread) |"
    )
    print("|---|---|---|---|---|---|---|---|---|")
    for mode, trained, held_out, unseen, contacts, speeds in rows:
        print(
            f"| {mode} | {trained.train_episodes} | {trained.seconds:.0f} | {held_out['meaning']:.3f} | "
            f"{unseen['meaning']:.3f} | {contacts['meaning']:.3f} | {contacts['exact']:.3f} | "
            f"{contacts['valid']:.3f} | {speeds[0]:,.0f} |"
        )


if __name__ == "__main__":
    main()
