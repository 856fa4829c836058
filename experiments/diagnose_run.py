"""What an online run has learned, from its last checkpoint (docs/results.md, ablations):

    .venv/bin/python experiments/diagnose_run.py RUN [--states 30]

- the training episodes, in blocks of 200: the share that touched the named object at some step and
  the share with a wrong-object contact (from the saved replay buffer); then the same in blocks of
  2,000, and in how many of the last 50 blocks of 200 each of the two leads;
- the critic: Q at the transitions with reward 0 against the others, and at states a few steps after
  the start, Q of a unit action towards the named object, towards the other one, upwards and zero,
  with how often it prefers the named object (0.5 is chance);
- the deterministic policy: the mean size of its actions.
"""

from __future__ import annotations

import argparse
import json
from pathlib import Path

import numpy as np
import torch

from lanro.agent.checkpoint import load_agent
from lanro.agent.networks import Instructions
from lanro.agent.policy import AgentPolicy
from lanro.env.core import LanroEnv
from lanro.env.policies import goal_index


def q_values(agent, states: np.ndarray, actions: np.ndarray, tokens: np.ndarray) -> np.ndarray:
    """min over the critics of Q(s, a, instruction) for raw observations."""
    with torch.no_grad():
        state = agent.normaliser.normalise(torch.as_tensor(states, dtype=torch.float32))
        words = Instructions(torch.as_tensor(tokens, dtype=torch.int64))
        action = torch.as_tensor(actions, dtype=torch.float32)
        values = torch.stack([critic(state, action, words) for critic in agent.critics.members])
    return values.min(0).values.numpy()


def contact_summary(touched: np.ndarray, wrong: np.ndarray, block: int = 200, last: int = 50) -> list[str]:
    """Lines summing up per-episode flags (named object touched, wrong-object contact): their shares in
    blocks of ``10 * block`` episodes, and in how many of the ``last`` blocks of ``block`` (whole
    blocks only) the named object leads, the other one leads, or the two tie."""
    big = 10 * block
    whole = len(touched) // block
    starts = [b * block for b in range(max(0, whole - last), whole)]
    lines = []
    for label, flags in (("named object", touched), ("wrong-object contact", wrong)):
        shares = " / ".join(f"{flags[s : s + big].mean():.3g}" for s in range(0, len(flags), big))
        lines.append(f"  blocks of {big}: {label} {shares}")
    named, other = (np.array([flags[s : s + block].mean() for s in starts]) for flags in (touched, wrong))
    lines.append(
        f"  of the last {len(starts)} blocks of {block}: the named object leads in {(named > other).sum()},"
        f" the other in {(named < other).sum()}, tied in {(named == other).sum()}"
    )
    return lines


def replay_report(agent, replay: Path) -> None:
    """Episode outcomes over time and Q at rewarded transitions."""
    index = json.loads((replay / "episodes.json").read_text())
    success, reward = np.load(replay / "success.npy"), np.load(replay / "reward.npy")
    starts, lengths = index["starts"], index["lengths"]
    touched = np.array([success[s : s + n].any() for s, n in zip(starts, lengths, strict=True)])
    wrong = np.array(index["contact_step"]) >= 0
    for block in range(0, len(starts), 200):
        part = slice(block, block + 200)
        print(
            f"  episodes {block:>6}-{block + 199:<6} touched the named object {touched[part].mean():.2f}"
            f", wrong-object contact {wrong[part].mean():.2f}"
        )
    print("\n".join(contact_summary(touched, wrong)))
    states, actions = np.load(replay / "state.npy"), np.load(replay / "action.npy")
    tokens = np.load(replay / "instruction.npy")
    rewarded = np.flatnonzero(reward == 0)[:500]
    others = np.flatnonzero(reward != 0)[:: max(1, len(reward) // 500)][:500]
    print(
        f"  transitions with reward 0: {(reward == 0).mean():.4f}; Q there "
        f"{q_values(agent, states[rewarded], actions[rewarded], tokens[rewarded]).mean():.2f}, "
        f"elsewhere {q_values(agent, states[others], actions[others], tokens[others]).mean():.2f}"
    )


def direction_report(agent, mode: str, count: int) -> None:
    """Which direction the critic values at states five steps after the start, in the run's ``mode``
    (with more than two objects, "other" is the best of the other objects)."""
    env = LanroEnv(mode=mode)
    layout, language = env.layout, env.language
    rows = []
    for seed in range(count):
        obs, _ = env.reset(seed=2000 + seed)
        for _ in range(5):
            obs, *_ = env.step(np.array([0.0, 0.0, -0.8]))
        observation, goal = obs["observation"], goal_index(layout, language, obs)
        directions = {}
        for index in range(layout.num_objects):
            towards = layout.object_position(observation, index) - observation[:3]
            directions["named" if index == goal else f"other {index}"] = towards / np.linalg.norm(towards)
        directions |= {"up": np.array([0.0, 0.0, 1.0]), "zero": np.zeros(3)}
        q = dict(
            zip(
                directions,
                q_values(
                    agent,
                    np.repeat(observation[None], len(directions), 0),
                    np.stack(list(directions.values())),
                    np.repeat(obs["instruction"][None], len(directions), 0),
                ),
                strict=True,
            )
        )
        others = [value for key, value in q.items() if key.startswith("other")]
        rows.append({"named": q["named"], "other": max(others), "up": q["up"], "zero": q["zero"]})
    means = ", ".join(f"{key} {np.mean([row[key] for row in rows]):.2f}" for key in rows[0])
    prefers = np.mean([row["named"] > row["other"] for row in rows])
    print(f"  Q of a unit action: {means}; prefers the named object in {prefers:.2f} of {count} states")
    policy = AgentPolicy(agent.actor, agent.normaliser, deterministic=True)
    actions = []
    for seed in range(5):
        obs, _ = env.reset(seed=3000 + seed)
        for _ in range(50):
            action = policy.act(obs)
            actions.append(action)
            obs, *_ = env.step(action)
    sizes = " ".join(f"{value:.2f}" for value in np.abs(actions).mean(0))
    print(f"  deterministic policy: mean |action| per axis {sizes}")
    env.close()


def main() -> None:
    """Print the diagnosis of one run."""
    parser = argparse.ArgumentParser(
        description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter
    )
    parser.add_argument("run", type=Path)
    parser.add_argument("--states", type=int, default=30)
    args = parser.parse_args()
    torch.set_num_threads(1)
    agent, _ = load_agent(args.run / "checkpoints" / "latest" / "agent")
    print(f"{args.run}:")
    replay_report(agent, args.run / "checkpoints" / "latest" / "replay")
    mode = json.loads((args.run / "config.json").read_text())["mode"]
    direction_report(agent, mode, args.states)


if __name__ == "__main__":
    main()
