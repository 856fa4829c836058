"""Rollout action speed: a policy that encodes its instruction once per episode against one that encodes
it at every step (the per-step action of every rollout worker, collection and evaluation).

    .venv/bin/python benchmarks/policy_act_speed.py [--mode colorshape] [--steps 2000] [--rounds 10]

Both act on the same observations with the same weights, one torch thread, in alternating rounds; the
benchmark checks that their actions are identical, then prints ms per action of each and the median over
rounds of (per-step encoding) / (once per episode) with its 95 % bootstrap interval.
"""

from __future__ import annotations

import argparse
import time

import numpy as np
import torch

from lanro.agent.lcsac import LcsacAgent, SacConfig, Sizes
from lanro.agent.networks import Instructions
from lanro.agent.policy import AgentPolicy
from lanro.env import LanroEnv
from lanro.env.robot import ACTION_SIZE
from workloads import median_interval

EPISODE_STEPS = 50


class PerStepEncoding:
    """The reference: encodes the instruction anew at every step, as the policy once did."""

    def __init__(self, agent: LcsacAgent) -> None:
        self.agent = agent
        self.generator = torch.Generator().manual_seed(0)

    def reset(self, observation: dict, seed: int) -> None:
        """Seed the action noise."""
        self.generator = torch.Generator().manual_seed(seed)

    @torch.no_grad()
    def act(self, observation: dict) -> np.ndarray:
        """One sampled action."""
        obs = self.agent.normaliser.normalise(
            torch.as_tensor(observation["observation"], dtype=torch.float32)[None]
        )
        tokens = Instructions(torch.as_tensor(observation["instruction"], dtype=torch.int64)[None])
        return self.agent.actor.sample(obs, tokens, self.generator)[0][0].numpy()


def recorded_observations(mode: str, steps: int, seed: int) -> list[dict]:
    """Observations of random-action episodes in the real environment."""
    env = LanroEnv(mode=mode, num_objects=2)
    rng = np.random.default_rng(seed)
    observations: list[dict] = []
    obs, _ = env.reset(seed=seed)
    while len(observations) < steps:
        observations.append({k: np.array(v) for k, v in obs.items()})
        obs, _, terminated, truncated, _ = env.step(rng.uniform(-1, 1, ACTION_SIZE).astype(np.float32))
        if terminated or truncated:
            obs, _ = env.reset(seed=int(rng.integers(1 << 30)))
    env.close()
    return observations


def time_policy(policy, observations: list[dict]) -> tuple[float, np.ndarray]:
    """Seconds to act on every observation, resetting every episode, and the actions."""
    actions = []
    start = time.perf_counter()
    for index, observation in enumerate(observations):
        if index % EPISODE_STEPS == 0:
            policy.reset(observation, seed=index)
        actions.append(policy.act(observation))
    return time.perf_counter() - start, np.stack(actions)


def main() -> None:
    """Run the comparison and print it."""
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--mode", default="colorshape")
    parser.add_argument("--steps", type=int, default=2000)
    parser.add_argument("--rounds", type=int, default=10)
    args = parser.parse_args()
    torch.set_num_threads(1)
    observations = recorded_observations(args.mode, args.steps, seed=0)
    probe = LanroEnv(mode=args.mode, num_objects=2)
    sizes = Sizes(probe.layout.size, ACTION_SIZE, probe.language.size)
    probe.close()
    agent = LcsacAgent(sizes, SacConfig(), seed=0)
    agent.normaliser.update(np.stack([o["observation"] for o in observations]))
    cached = AgentPolicy(agent.actor, agent.normaliser)
    reference = PerStepEncoding(agent)
    per_step, once = [], []
    for _ in range(args.rounds):
        seconds_ref, actions_ref = time_policy(reference, observations)
        seconds_once, actions_once = time_policy(cached, observations)
        if not np.array_equal(actions_ref, actions_once):
            raise SystemExit(
                "the two policies disagree: the cached language features are not the same numbers"
            )
        per_step.append(seconds_ref / len(observations))
        once.append(seconds_once / len(observations))
    ratios = np.array(per_step) / np.array(once)
    low, high = median_interval(ratios)
    print(f"mode {args.mode}, {args.steps} actions x {args.rounds} rounds, actions identical")
    print(f"encoded every step:  {1e3 * min(per_step):.3f} ms per action (best round)")
    print(f"encoded once:        {1e3 * min(once):.3f} ms per action (best round)")
    print(f"every step / once: median of rounds {np.median(ratios):.2f} (95 % interval {low:.2f}-{high:.2f})")


if __name__ == "__main__":
    main()
