"""What verifying a dataset on every read costs: each command that reads a dataset, run as a user runs
it, with the checks and without them, on a large dataset.

    .venv/bin/python benchmarks/verify_cost.py [--frames 500000] [--rounds 5] [--work-dir bench-data]

The dataset is the tiled ColorShape dataset of ``benchmarks/relabel_speed.py`` (``--frames`` frames,
reused when present). Each round runs every command twice, in alternating order, each in a fresh
process: as it ships (metadata checks on opening, every data file hashed, in a second thread while it
is decoded, before its frames are used) and with the data files' hashing switched off (the peer: the
same command trusting its input). The commands:
  - ``info``: ``lanro-data info``;
  - ``relabel``: ``lanro-relabel --with heir`` into a new dataset;
  - ``export``: ``lanro-data export`` to Minari;
  - ``train``: ``lanro-train --offline`` for a single update and one evaluation episode (the shortest
    training run, where reading the data is the largest share; real runs take minutes to hours).
Prints, per command, the median wall time with and without hashing, and the median of the per-round
ratios with its range (target: at most 1.10).
"""

from __future__ import annotations

import argparse
import os
import shutil
import statistics
import subprocess
import sys
import time
from pathlib import Path

from relabel_speed import tiled_dataset

TRUSTING = """
from lanro.datasets.reader import LanroDataset
read = LanroDataset._read_table
LanroDataset.verify_files = lambda self: None
LanroDataset._read_table = lambda self, verify=False: read(self, False)
"""


def command_lines(dataset: Path, work: Path) -> dict[str, tuple[str, list[str]]]:
    """Each measured command as (module with ``main``, arguments)."""
    train = ["--offline", "--dataset", str(dataset), "--steps", "1", "--eval-every", "1"]
    train += ["--eval-episodes", "1", "--threads", "1", "--out", str(work / "verify-run"), "--overwrite"]
    return {
        "info": ("lanro.datasets.cli", ["info", str(dataset)]),
        "relabel": (
            "lanro.relabel.cli",
            ["--with", "heir", "--in", str(dataset), "--out", str(work / "verify-heir"), "--overwrite"],
        ),
        "export": ("lanro.datasets.cli", ["export", str(dataset), "--out", str(work / "verify-minari")]),
        "train": ("lanro.train.cli", train),
    }


def run(module: str, argv: list[str], verified: bool, work: Path) -> float:
    """Wall seconds of one command in a fresh process."""
    shutil.rmtree(work / "verify-minari", ignore_errors=True)
    code = (TRUSTING if not verified else "") + (
        f"import sys\nfrom {module} import main\nsys.exit(main({argv!r}))\n"
    )
    env = {**os.environ, "LANRO_NO_PROGRESS": "1"}
    start = time.perf_counter()
    subprocess.run([sys.executable, "-c", code], check=True, env=env, stdout=subprocess.DEVNULL)
    return time.perf_counter() - start


def main() -> None:
    """Run the benchmark and print the comparison."""
    parser = argparse.ArgumentParser(
        description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter
    )
    parser.add_argument("--frames", type=int, default=500_000)
    parser.add_argument("--rounds", type=int, default=5)
    parser.add_argument("--work-dir", type=Path, default=Path("bench-data"))
    parser.add_argument(
        "--commands", nargs="+", choices=["info", "relabel", "export", "train"], help="default: all four"
    )
    args = parser.parse_args()
    args.work_dir.mkdir(parents=True, exist_ok=True)
    dataset = tiled_dataset(args.work_dir, args.frames)
    size = sum(f.stat().st_size for f in dataset.data_files) / 1e6
    print(f"input: {dataset.num_frames:,} frames in {len(dataset.data_files)} data files ({size:.0f} MB)")
    measured = command_lines(dataset.path, args.work_dir)
    measured = {name: line for name, line in measured.items() if not args.commands or name in args.commands}
    times: dict[str, dict[bool, list[float]]] = {name: {True: [], False: []} for name in measured}
    for module, argv in measured.values():  # warm the page cache once
        run(module, argv, True, args.work_dir)
    for round_index in range(args.rounds):
        for name, (module, argv) in measured.items():
            order = (True, False) if round_index % 2 == 0 else (False, True)
            for verified in order:
                times[name][verified].append(run(module, argv, verified, args.work_dir))
    for name in ("verify-heir", "verify-run", "verify-minari"):
        shutil.rmtree(args.work_dir / name, ignore_errors=True)
    print(f"{'command':<9} {'verified (s)':>12} {'trusting (s)':>12}   ratio, median of rounds (range)")
    for name, pair in times.items():
        ratios = [a / b for a, b in zip(pair[True], pair[False], strict=True)]
        print(
            f"{name:<9} {statistics.median(pair[True]):>12.2f} {statistics.median(pair[False]):>12.2f}   "
            f"{statistics.median(ratios):.3f} ({min(ratios):.3f}-{max(ratios):.3f})"
        )
    print("target: ratio at most 1.10")


if __name__ == "__main__":
    main()
