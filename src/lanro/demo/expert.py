"""``lanro-demo --expert``: the scripted expert rolled out in each mode."""

from __future__ import annotations

from lanro.env import LanroEnv, Mode
from lanro.env.core import EPISODE_STEPS
from lanro.env.policies import make_policy


def run_expert(mode: Mode, episodes: int, seed: int) -> tuple[int, int]:
    """Roll out the scripted expert for ``episodes`` seeded episodes; return (successes, episodes)."""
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
        print(
            f"  {mode.value:<10} episode {episode}: {env.instruction!r:<30} -> {mark} at step {EPISODE_STEPS}"
        )
    env.close()
    return successes, episodes
