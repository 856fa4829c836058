"""Collection with Ray on this machine's CPUs against the local multiprocess backend.

    .venv/bin/python benchmarks/ray_collect_speed.py [--episodes 400] [--workers 2] [--mode colorshape]

Needs Ray (``pip install -e '.[ray]'``). The same collection (noisy expert, expert signal recorded) is
run, alternating, three ways: the local backend with ``--workers`` processes; Ray with as many actors
on an instance started beforehand (what a user of a running cluster pays); and Ray starting and
stopping its own instance (what ``lanro-collect --backend ray`` without ``--address`` pays). All three
datasets have the same fingerprint; the script checks it and prints episodes/s and Ray's overhead.
"""

from __future__ import annotations

import argparse
import os
import shutil
import tempfile
import time
from pathlib import Path

from lanro.collect.collector import collect
from lanro.collect.config import CollectConfig


def timed(config: CollectConfig, out: Path, **kwargs) -> tuple[float, str]:
    """Seconds and fingerprint of one collection into a fresh directory."""
    shutil.rmtree(out, ignore_errors=True)
    start = time.perf_counter()
    summary = collect(config, out, **kwargs)
    return time.perf_counter() - start, summary.fingerprint


def main() -> None:
    """Run and print the comparison."""
    parser = argparse.ArgumentParser(
        description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter
    )
    parser.add_argument("--episodes", type=int, default=400)
    parser.add_argument("--workers", type=int, default=2)
    parser.add_argument("--mode", default="colorshape")
    parser.add_argument("--repeats", type=int, default=2)
    args = parser.parse_args()
    os.environ["LANRO_NO_PROGRESS"] = "1"
    import ray

    config = CollectConfig(mode=args.mode, episodes=args.episodes, hindsight_prob=1.0, seed=3)
    times: dict[str, list[float]] = {"local": [], "ray, running instance": [], "ray, own instance": []}
    prints = set()
    with tempfile.TemporaryDirectory() as scratch:
        out = Path(scratch) / "ds"
        for _ in range(args.repeats):
            seconds, fingerprint = timed(config, out, workers=args.workers)
            times["local"].append(seconds)
            prints.add(fingerprint)
            ray.init(num_cpus=args.workers, include_dashboard=False, log_to_driver=False)
            try:
                seconds, fingerprint = timed(config, out, workers=args.workers, backend="ray")
            finally:
                ray.shutdown()
            times["ray, running instance"].append(seconds)
            prints.add(fingerprint)
            seconds, fingerprint = timed(config, out, workers=args.workers, backend="ray")
            times["ray, own instance"].append(seconds)
            prints.add(fingerprint)
    assert len(prints) == 1, f"the backends disagree: {prints}"
    print(f"{args.episodes} {args.mode} episodes, {args.workers} workers, best of {args.repeats}")
    best = {name: min(values) for name, values in times.items()}
    for name, seconds in best.items():
        overhead = seconds / best["local"] - 1
        print(
            f"  {name:<24} {args.episodes / seconds:7.1f} episodes/s  ({seconds:5.1f} s, "
            f"overhead {overhead:+.0%} against local)"
        )
    print(f"  same fingerprint everywhere: {prints.pop()}")


if __name__ == "__main__":
    main()
