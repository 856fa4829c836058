"""What a critic ensemble costs per LCSAC update, against the default two critics in the same run.

    .venv/bin/python benchmarks/critic_ensemble_cost.py [--critics 5 10] [--rounds 30] [--updates 5]

Every agent learns from the same replay of real random-policy Default episodes, batch 1024, one torch
thread. Rounds alternate the agents (two critics, then each ensemble size with ``--target-critics``
2), so a round's ratio compares updates seconds apart on a noisy machine; it prints each ensemble's
updates/s relative to two critics, the median of the rounds with a bootstrap interval.
"""

from __future__ import annotations

import argparse

import numpy as np
import torch

from lanro.agent.lcsac import LcsacAgent, SacConfig, Sizes
from lanro.train.replay import EpisodeReplay
from sac_update_speed import ours as updates_per_second
from sac_update_speed import rollouts
from workloads import median_interval


def main() -> None:
    """Run and print the comparison."""
    parser = argparse.ArgumentParser(
        description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter
    )
    parser.add_argument("--critics", type=int, nargs="+", default=[5, 10], help="ensemble sizes to measure")
    parser.add_argument("--target-critics", type=int, default=2)
    parser.add_argument("--rounds", type=int, default=30)
    parser.add_argument("--updates", type=int, default=5, help="updates per round and agent")
    parser.add_argument("--batch", type=int, default=1024)
    parser.add_argument("--episodes", type=int, default=200, help="random-policy episodes in the replay")
    args = parser.parse_args()
    torch.set_num_threads(1)
    records = rollouts(args.episodes)
    sizes = Sizes(observation=records[0].states.shape[1], action=3, vocabulary=9)
    replay = EpisodeReplay(len(records) * 60, sizes.observation, sizes.action)
    for record in records:
        replay.add(record)
    counts = [2, *args.critics]
    agents = {}
    for count in counts:
        config = SacConfig(batch_size=args.batch, critics=count, target_critics=args.target_critics)
        agents[count] = LcsacAgent(sizes, config, seed=0)
        agents[count].normaliser.update(replay.state[: len(replay)])
        updates_per_second(agents[count], replay, 2, args.batch)  # warm-up
    rates: dict[int, list[float]] = {count: [] for count in counts}
    for _ in range(args.rounds):
        for count in counts:
            rates[count].append(updates_per_second(agents[count], replay, args.updates, args.batch))
    base = np.array(rates[2])
    print(f"batch {args.batch}, 1 torch thread, {args.rounds} rounds of {args.updates} updates per agent")
    print(f"  2 critics: {np.median(base):.1f} updates/s (median round)")
    for count in args.critics:
        ratios = np.array(rates[count]) / base
        low, high = median_interval(ratios)
        print(
            f"  {count} critics, target over {args.target_critics}: {np.median(rates[count]):.1f} updates/s,"
            f" {np.median(ratios):.2f}x the speed of 2 critics ({low:.2f}-{high:.2f})"
        )


if __name__ == "__main__":
    main()
