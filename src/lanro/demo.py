"""The README's demo: for now a short expert rollout in each mode that prints its success.

Later stages (collect, relabel, train, evaluate) join this pipeline as their issues land.
"""

from __future__ import annotations

import argparse
import time

from lanro.env import LanroEnv, Mode
from lanro.env.policies import make_policy


def run_expert(mode: Mode, episodes: int, seed: int) -> tuple[int, int]:
    """Roll out the scripted expert for ``episodes`` seeded episodes; return (successes, signals)."""
    env = LanroEnv(mode=mode, hindsight_prob=0.25)
    policy = make_policy("expert", env.layout, env.language)
    successes = 0
    for episode in range(episodes):
        obs, info = env.reset(seed=seed + episode)
        policy.reset(obs)
        done = False
        while not done:
            obs, _, terminated, truncated, info = env.step(policy.act(obs))
            done = terminated or truncated
        successes += bool(info["is_success"])
        mark = "success" if info["is_success"] else "failure"
        print(f"  {mode.value:<10} episode {episode}: {env.instruction!r:<30} -> {mark} at step 50")
    env.close()
    return successes, episodes


def main(argv: list[str] | None = None) -> int:
    """Entry point of ``lanro-demo``."""
    parser = argparse.ArgumentParser(
        prog="lanro-demo",
        description="Run the scripted expert in the LANRO environment and print its success.",
    )
    parser.add_argument("--episodes", type=int, default=3, help="episodes per mode (default 3)")
    parser.add_argument("--seed", type=int, default=0, help="seed of the first episode (default 0)")
    parser.add_argument(
        "--mode", choices=[m.value for m in Mode], action="append", help="mode(s) to run (default: all four)"
    )
    args = parser.parse_args(argv)
    if args.episodes < 1:
        parser.error("--episodes must be at least 1")
    modes = [Mode(m) for m in args.mode] if args.mode else list(Mode)
    start = time.perf_counter()
    total = wins = 0
    for mode in modes:
        won, ran = run_expert(mode, args.episodes, args.seed)
        wins, total = wins + won, total + ran
    print(f"expert success at the final step: {wins}/{total} episodes ({time.perf_counter() - start:.1f} s)")
    return 0 if wins > 0 else 1


if __name__ == "__main__":
    raise SystemExit(main())
