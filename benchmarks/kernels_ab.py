"""Interleaved A/B of the update's hand-written backward pass (the grouped GRU) against plain autograd.

    .venv/bin/python benchmarks/kernels_ab.py [--updates 10] [--repeats 40] [--batch 1024]

Two agents with the same weights learn from the same 10,000 real transitions (random-policy Default
episodes), batch 1024, one torch thread: one with the hand-written pass (``Kernels()``), one with plain
autograd (``Kernels.plain()``). Rounds alternate the two (a rotating order), ``--updates`` updates
each, so a round compares runs seconds apart on a noisy machine. It prints the median over rounds of
(time with plain autograd) / (time with the pass), with a 95 % bootstrap interval: above 1 the pass
pays for its code. (The squashed sample's and the policy value's hand-written passes, measured the
same way, did not pay and were removed: docs/benchmarks.md.)
"""

from __future__ import annotations

import argparse
import time

import numpy as np
import torch

from lanro.agent.lcsac import Kernels, LcsacAgent, SacConfig, Sizes
from lanro.env.robot import ACTION_SIZE
from lanro.train.replay import EpisodeReplay
from workloads import median_interval, replay_of_random_episodes

VARIANTS = {"hand-written": Kernels(), "plain autograd": Kernels.plain()}
PASSES = {"grouped GRU": "plain autograd"}


def seconds(agent: LcsacAgent, replay: EpisodeReplay, updates: int, batch: int, seed: int) -> float:
    """Wall time of ``updates`` updates (replay sampling included)."""
    rng = np.random.default_rng(seed)
    start = time.perf_counter()
    for _ in range(updates):
        agent.update(replay.sample(batch, rng))
    return time.perf_counter() - start


def main() -> None:
    """Run and print the A/B."""
    parser = argparse.ArgumentParser(
        description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter
    )
    parser.add_argument("--updates", type=int, default=10, help="updates per round and variant")
    parser.add_argument("--repeats", type=int, default=40, help="rounds")
    parser.add_argument("--batch", type=int, default=1024)
    args = parser.parse_args()
    torch.set_num_threads(1)
    replay = replay_of_random_episodes(200)
    sizes = Sizes(observation=replay.state.shape[1], action=ACTION_SIZE, vocabulary=9)
    agents = {}
    for name, kernels in VARIANTS.items():
        agent = LcsacAgent(sizes, SacConfig(batch_size=args.batch), seed=0, kernels=kernels)
        agent.normaliser.update(replay.state[: len(replay)])
        seconds(agent, replay, 3, args.batch, seed=99)  # warm-up
        agents[name] = agent
    times: dict[str, list[float]] = {name: [] for name in VARIANTS}
    names = list(VARIANTS)
    for round_index in range(args.repeats):
        shift = round_index % len(names)
        for name in names[shift:] + names[:shift]:  # a rotating order: no variant always runs first
            times[name].append(seconds(agents[name], replay, args.updates, args.batch, seed=round_index))
    hand = np.array(times["hand-written"])
    print(f"batch {args.batch}, 1 torch thread, {args.repeats} rounds of {args.updates} updates per variant")
    for name in names:
        print(f"  {name:<20} best {args.updates / min(times[name]):6.1f} updates/s")
    print("  plain / hand-written time per round (median, 95 % bootstrap interval); above 1: the pass pays")
    for label, variant in PASSES.items():
        ratios = np.array(times[variant]) / hand
        median, (low, high) = float(np.median(ratios)), median_interval(ratios)
        print(f"    {label:<16} {median:5.3f} ({low:5.3f}-{high:5.3f})")


if __name__ == "__main__":
    main()
