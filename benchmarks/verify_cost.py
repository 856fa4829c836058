"""What verifying a dataset on every read costs: each command that reads a dataset, with and without
the checks, on a large dataset.

    .venv/bin/python benchmarks/verify_cost.py [--frames 500000] [--rounds 5] [--work-dir bench-data]

The dataset is the tiled ColorShape dataset of ``benchmarks/relabel_speed.py`` (``--frames`` frames,
reused when present). Each round runs, in alternating order, every measured command once as it ships
(metadata checks on opening, every data file hashed before its frames are used) and once with the data
files' hashing switched off (the peer: the same command trusting its input). Measured, in-process, as
the commands do it:
  - ``info``: open, summary over every episode (what ``lanro-data info`` prints);
  - ``relabel``: HEIR relabelling into a new dataset (``lanro-relabel --with heir``);
  - ``train-load``: opening the dataset and building the offline trainer's transition arrays (what
    ``lanro-train --offline`` does before its first update; the updates themselves take far longer).
Prints, per command, the median time with and without hashing over the rounds, and the median of the
per-round ratios with its range (target: at most 1.10).
"""

from __future__ import annotations

import argparse
import shutil
import statistics
import time
from collections.abc import Callable
from contextlib import contextmanager
from pathlib import Path

from lanro.datasets.cli import summary
from lanro.datasets.reader import LanroDataset
from lanro.relabel.hindsight import RelabelConfig
from lanro.relabel.pipeline import relabel_dataset
from lanro.train.dataset_source import DatasetSource
from relabel_speed import tiled_dataset


@contextmanager
def hashing(enabled: bool):
    """The data files' hashing as shipped, or switched off (the peer)."""
    original = LanroDataset.verify_files
    if not enabled:
        LanroDataset.verify_files = lambda self: None
    try:
        yield
    finally:
        LanroDataset.verify_files = original


def commands(path: Path, work: Path) -> dict[str, Callable[[], None]]:
    """The measured commands, each reading the dataset at ``path`` from scratch."""
    return {
        "info": lambda: summary(LanroDataset(path)),
        "relabel": lambda: relabel_dataset(
            LanroDataset(path), work / "verify-heir", "heir", RelabelConfig(), overwrite=True
        ),
        "train-load": lambda: DatasetSource([LanroDataset(path)]),
    }


def timed(call: Callable[[], None]) -> float:
    """Seconds one call takes."""
    start = time.perf_counter()
    call()
    return time.perf_counter() - start


def main() -> None:
    """Run the benchmark and print the comparison."""
    parser = argparse.ArgumentParser(
        description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter
    )
    parser.add_argument("--frames", type=int, default=500_000)
    parser.add_argument("--rounds", type=int, default=5)
    parser.add_argument("--work-dir", type=Path, default=Path("bench-data"))
    args = parser.parse_args()
    args.work_dir.mkdir(parents=True, exist_ok=True)
    dataset = tiled_dataset(args.work_dir, args.frames)
    size = sum(f.stat().st_size for f in dataset.data_files) / 1e6
    print(f"input: {dataset.num_frames:,} frames in {len(dataset.data_files)} data files ({size:.0f} MB)")
    measured = commands(dataset.path, args.work_dir)
    times: dict[str, dict[bool, list[float]]] = {name: {True: [], False: []} for name in measured}
    for call in measured.values():  # warm the page cache once
        with hashing(True):
            call()
    for round_index in range(args.rounds):
        for name, call in measured.items():
            order = (True, False) if round_index % 2 == 0 else (False, True)
            for enabled in order:
                with hashing(enabled):
                    times[name][enabled].append(timed(call))
    shutil.rmtree(args.work_dir / "verify-heir", ignore_errors=True)
    print(f"{'command':<11} {'verified (s)':>12} {'trusting (s)':>12} {'ratio, median (range)':>24}")
    for name, pair in times.items():
        ratios = [a / b for a, b in zip(pair[True], pair[False], strict=True)]
        print(
            f"{name:<11} {statistics.median(pair[True]):>12.2f} {statistics.median(pair[False]):>12.2f} "
            f"{statistics.median(ratios):>10.3f} ({min(ratios):.3f}-{max(ratios):.3f})"
        )
    print("target: ratio at most 1.10")


if __name__ == "__main__":
    main()
