"""What a variant of the agent costs per LCSAC update, against the default agent in the same run:
critic ensembles (``--critics N``, target over ``--target-critics``) and the language gate.

    .venv/bin/python benchmarks/update_variant_cost.py [--critics 5 10] [--language-gate] [--rounds 30]

Every agent learns from the same replay of real random-policy Default episodes, batch 1024, one torch
thread. Rounds alternate the agents (the default two critics, then each variant), so a round's ratio
compares updates seconds apart on a noisy machine; it prints each variant's updates/s relative to the
default agent, the median of the rounds with a bootstrap interval.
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

DEFAULT = "2 critics"


def variants(
    critics: list[int], target_critics: int, language_gate: bool, batch: int
) -> dict[str, SacConfig]:
    """The default agent's config and each variant's, by label."""
    configs = {DEFAULT: SacConfig(batch_size=batch)}
    for count in critics:
        label = f"{count} critics, target over {target_critics}"
        configs[label] = SacConfig(batch_size=batch, critics=count, target_critics=target_critics)
    if language_gate:
        configs["language gate"] = SacConfig(batch_size=batch, language_gate=True)
    return configs


def main() -> None:
    """Run and print the comparison."""
    parser = argparse.ArgumentParser(
        description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter
    )
    parser.add_argument(
        "--critics", type=int, nargs="*", default=[5, 10], help="ensemble sizes (none given: no ensemble)"
    )
    parser.add_argument("--target-critics", type=int, default=2)
    parser.add_argument("--language-gate", action="store_true", help="also measure the language gate")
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
    agents = {}
    for label, config in variants(args.critics, args.target_critics, args.language_gate, args.batch).items():
        agents[label] = LcsacAgent(sizes, config, seed=0)
        agents[label].normaliser.update(replay.state[: len(replay)])
        updates_per_second(agents[label], replay, 2, args.batch)  # warm-up
    rates: dict[str, list[float]] = {label: [] for label in agents}
    for _ in range(args.rounds):
        for label, agent in agents.items():
            rates[label].append(updates_per_second(agent, replay, args.updates, args.batch))
    base = np.array(rates[DEFAULT])
    print(f"batch {args.batch}, 1 torch thread, {args.rounds} rounds of {args.updates} updates per agent")
    print(f"  {DEFAULT}: {np.median(base):.1f} updates/s (median round)")
    for label in list(agents)[1:]:
        ratios = np.array(rates[label]) / base
        low, high = median_interval(ratios)
        print(
            f"  {label}: {np.median(rates[label]):.1f} updates/s,"
            f" {np.median(ratios):.2f}x the speed of {DEFAULT} ({low:.2f}-{high:.2f})"
        )


if __name__ == "__main__":
    main()
