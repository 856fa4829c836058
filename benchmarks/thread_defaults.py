"""Which torch thread count to default to: the offline update and HIPSS training, 1 against 2 threads,
with both cores idle and with one kept busy by another process (what the other work of a machine, or
the rollout workers of online training, do).

    .venv/bin/python benchmarks/thread_defaults.py [--rounds 8] [--updates 10]

Rounds alternate the thread counts, so each ratio compares runs seconds apart on a noisy machine. For
each workload and condition it prints the best rate of each count and how much slower the default is
than the best count (the aim: at most 1.2x in every condition).
"""

from __future__ import annotations

import argparse
import contextlib
import time

import numpy as np
import torch

from lanro.agent.lcsac import LcsacAgent, SacConfig, Sizes
from lanro.env.robot import ACTION_SIZE
from lanro.train.replay import EpisodeReplay
from workloads import busy_core, replay_of_random_episodes

COUNTS = (1, 2)


def update_rate(agent: LcsacAgent, replay: EpisodeReplay, updates: int, threads: int) -> float:
    """Offline-style updates per second with ``threads`` torch threads."""
    torch.set_num_threads(threads)
    rng = np.random.default_rng(threads)
    start = time.perf_counter()
    for _ in range(updates):
        agent.update(replay.sample(agent.config.batch_size, rng))
    return updates / (time.perf_counter() - start)


def measure(agent: LcsacAgent, replay: EpisodeReplay, rounds: int, updates: int, busy: bool) -> dict:
    """Best updates/s per thread count over ``rounds`` alternating rounds."""
    rates: dict[int, list[float]] = {count: [] for count in COUNTS}
    with busy_core() if busy else contextlib.nullcontext():
        for index in range(rounds):
            order = COUNTS if index % 2 == 0 else COUNTS[::-1]
            for count in order:
                rates[count].append(update_rate(agent, replay, updates, count))
    return {count: max(values) for count, values in rates.items()}


def weights_after(replay: EpisodeReplay, sizes: Sizes, updates: int, threads: int) -> dict:
    """The actor's weights after ``updates`` updates from one seed and one batch order."""
    torch.set_num_threads(threads)
    agent = LcsacAgent(sizes, SacConfig(batch_size=1024, bc_weight=2.5), seed=3)
    agent.normaliser.update(replay.state[: len(replay)])
    rng = np.random.default_rng(0)
    for _ in range(updates):
        agent.update(replay.sample(agent.config.batch_size, rng))
    return {name: value.clone() for name, value in agent.actor.state_dict().items()}


def numerics(replay: EpisodeReplay, sizes: Sizes, updates: int = 60) -> float:
    """The largest difference between the actor's weights trained with 1 and with 2 threads (0.0: the
    count does not change the results, so it could follow the machine's load)."""
    one, two = (weights_after(replay, sizes, updates, threads) for threads in COUNTS)
    return max(float((one[name] - two[name]).abs().max()) for name in one)


def main() -> None:
    """Run and print the comparison."""
    parser = argparse.ArgumentParser(
        description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter
    )
    parser.add_argument("--rounds", type=int, default=8)
    parser.add_argument("--updates", type=int, default=10)
    parser.add_argument("--default", type=int, default=1, help="the default thread count to judge")
    args = parser.parse_args()
    replay = replay_of_random_episodes(200)
    sizes = Sizes(observation=replay.state.shape[1], action=ACTION_SIZE, vocabulary=9)
    agent = LcsacAgent(sizes, SacConfig(batch_size=1024, bc_weight=2.5))
    agent.normaliser.update(replay.state[: len(replay)])
    update_rate(agent, replay, 3, 1)  # warm-up
    print(f"offline update, batch 1024, best of {args.rounds} rounds of {args.updates} updates")
    for busy in (False, True):
        best = measure(agent, replay, args.rounds, args.updates, busy)
        top = max(best.values())
        shown = ", ".join(f"{count} thread{'s' * (count > 1)} {rate:5.1f}/s" for count, rate in best.items())
        slower = top / best[args.default]
        condition = "one core busy" if busy else "both cores idle"
        print(f"  {condition:<16} {shown}; default {args.default}: {slower:.2f}x")
    difference = numerics(replay, sizes)
    print(f"actor weights after 60 updates, 1 vs 2 threads: largest difference {difference:.2e}")


if __name__ == "__main__":
    main()
