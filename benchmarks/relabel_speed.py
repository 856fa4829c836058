"""HEIR relabelling speed against simply reading and rewriting the same dataset with the same writer.

    .venv/bin/python benchmarks/relabel_speed.py [--frames 500000] [--repeats 2] [--work-dir bench-data]

A 200-episode noisy-expert ColorShape dataset (every expert signal recorded) is collected once and
tiled into a dataset of ``--frames`` frames (its episodes written again and again; the content repeats,
the sizes are real). Then, alternating, best of ``--repeats``:
  - baseline: open the dataset with LanroDataset and write every episode into a new dataset with
    DatasetWriter (what any derived dataset costs at least);
  - HEIR: ``relabel_dataset(..., "heir")`` with lanro-relabel's defaults (final, k = 50: each signal's
    whole approach) and with the paper's strategy (future, k = 2): the same read and rewrite plus one
    relabelled episode per expert signal.
Prints the times and each HEIR's ratio to the baseline (target: at most 2x).
"""

from __future__ import annotations

import argparse
import shutil
import time
from pathlib import Path

from lanro.collect.collector import collect
from lanro.collect.config import CollectConfig
from lanro.datasets.errors import DatasetError
from lanro.datasets.reader import LanroDataset
from lanro.datasets.writer import DatasetWriter
from lanro.hindsight.relabelling import PAPER_K, PAPER_STRATEGY, RelabelConfig
from lanro.relabel.pipeline import relabel_dataset

SEED_EPISODES = 200


def tiled_dataset(work: Path, frames: int) -> LanroDataset:
    """A dataset of at least ``frames`` frames made of repeated collected episodes (reused if present)."""
    path = work / f"tiled-{frames}"
    try:
        return LanroDataset(path)
    except DatasetError:
        pass
    seed_path = work / "cs-noisy-200"
    try:
        seed = LanroDataset(seed_path)
    except DatasetError:
        config = CollectConfig(
            mode="colorshape", episodes=SEED_EPISODES, policy="noisy-expert", seed=7, hindsight_prob=1.0
        )
        collect(config, seed_path, workers=2, overwrite=seed_path.exists())
        seed = LanroDataset(seed_path)
    records = [seed.episode(i) for i in range(seed.num_episodes)]
    metadata = {"content": {**seed.content, "source": {"kind": "benchmark tiling"}}, "created": {}}
    with DatasetWriter(path, seed.shapes, metadata, overwrite=path.exists()) as writer:
        written = 0
        while written < frames:
            for record in records:
                writer.add(record)
                written += record.length
                if written >= frames:
                    break
        writer.close()
    return LanroDataset(path)


def rewrite(path: Path, out: Path) -> float:
    """Seconds to open ``path`` and write all its episodes to ``out``."""
    start = time.perf_counter()
    source = LanroDataset(path)
    metadata = {"content": {**source.content, "source": {"kind": "rewrite"}}, "created": {}}
    with DatasetWriter(out, source.shapes, metadata, overwrite=True) as writer:
        for index in range(source.num_episodes):
            writer.add(source.episode(index))
        writer.close()
    return time.perf_counter() - start


HEIR_CONFIGS = {  # what is timed: lanro-relabel's defaults, and the paper's strategy
    "defaults (final, k 50)": RelabelConfig(),
    "paper (future, k 2)": RelabelConfig(PAPER_STRATEGY, PAPER_K),
}


def heir(path: Path, out: Path, config: RelabelConfig) -> tuple[float, int]:
    """Seconds to open ``path`` and relabel it with HEIR under ``config`` into ``out``; transitions
    relabelled."""
    start = time.perf_counter()
    report = relabel_dataset(LanroDataset(path), out, "heir", config, overwrite=True)
    return time.perf_counter() - start, report.transitions_relabelled


def main() -> None:
    """Run the benchmark and print the comparison."""
    parser = argparse.ArgumentParser(
        description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter
    )
    parser.add_argument("--frames", type=int, default=500_000)
    parser.add_argument("--repeats", type=int, default=2)
    parser.add_argument("--work-dir", type=Path, default=Path("bench-data"))
    args = parser.parse_args()
    args.work_dir.mkdir(parents=True, exist_ok=True)
    dataset = tiled_dataset(args.work_dir, args.frames)
    print(
        f"input: {dataset.num_frames:,} frames, {dataset.num_episodes:,} episodes "
        f"({(dataset.episodes['hindsight_step'] >= 0).sum():,} with an expert signal)"
    )
    baseline: list[float] = []
    ours: dict[str, list[float]] = {name: [] for name in HEIR_CONFIGS}
    relabelled: dict[str, int] = {}
    for _ in range(args.repeats):
        baseline.append(rewrite(dataset.path, args.work_dir / "rewrite-out"))
        for name, config in HEIR_CONFIGS.items():
            seconds, relabelled[name] = heir(dataset.path, args.work_dir / "heir-out", config)
            ours[name].append(seconds)
    for name in ("rewrite-out", "heir-out"):
        shutil.rmtree(args.work_dir / name, ignore_errors=True)
    b = min(baseline)
    print(f"read + rewrite: {b:.1f} s ({dataset.num_frames / b:,.0f} frames/s)")
    for name, times in ours.items():
        h = min(times)
        print(
            f"HEIR, {name}: {h:.1f} s ({dataset.num_frames / h:,.0f} frames/s, "
            f"{relabelled[name]:,} transitions added); ratio to rewrite {h / b:.2f} (target <= 2)"
        )


if __name__ == "__main__":
    main()
