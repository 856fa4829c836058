"""LCSAC update throughput against Stable-Baselines3 SAC and against a minimal PyTorch floor.

    .venv/bin/python benchmarks/sac_update_speed.py [--updates 10] [--repeats 100] [--batch 1024]

Needs stable-baselines3 (``pip install -e '.[bench]'``). All three learn from the same 10,000 real
transitions (random-policy Default episodes), batch 1024, one torch thread, in ``--repeats`` rounds
that alternate the three, ``--updates`` updates each (about 5 minutes with the defaults):
  - ours: ``LcsacAgent.update(EpisodeReplay.sample(...))``, sampling and statistics included;
  - floor: the same (simultaneous) SAC maths on our networks written as a bare loop on one fixed,
    pre-normalised batch (no sampling, no normaliser, no statistics);
  - SB3: ``SAC("MlpPolicy")`` with net_arch [256, 256] (two critics, auto entropy) on the flattened
    observation (state + instruction tokens), ``model.train(gradient_steps, batch_size)``.
It prints the median of the per-round ratios (ours / SB3, ours / floor) with a bootstrap interval, and
the best round of each against the best of the others: rounds alternate the three, so a round's ratio
compares runs seconds apart (more, shorter rounds pair them more closely on a noisy machine and narrow
the interval).
Then the thread check: our update with 1 and 2 torch threads while another process keeps one core
busy (what env workers do during online training).
"""

from __future__ import annotations

import argparse
import time

import numpy as np
import torch
import torch.nn.functional as F

from lanro.agent.lcsac import LcsacAgent, SacConfig, Sizes
from lanro.agent.networks import Instructions, encode_together, squashed_sample
from lanro.agent.policy_value import policy_value
from lanro.datasets.episode import EpisodeRecord
from lanro.env.core import LanroEnv
from lanro.env.policies import RandomPolicy
from lanro.train.replay import EpisodeReplay
from workloads import busy_core, median_interval


def rollouts(episodes: int) -> list[EpisodeRecord]:
    """Random-policy Default episodes as records."""
    env = LanroEnv(mode="default")
    policy = RandomPolicy()
    records = []
    for index in range(episodes):
        obs, _ = env.reset(seed=index)
        policy.reset(obs, seed=index)
        rows = {k: [] for k in ("s", "a", "r", "n", "t", "u", "x")}
        done = False
        while not done:
            action = policy.act(obs)
            nxt, reward, terminated, truncated, info = env.step(action)
            for key, value in zip(
                "sarntux",
                (
                    obs["observation"],
                    action,
                    reward,
                    nxt["observation"],
                    terminated,
                    truncated,
                    info["is_success"],
                ),
                strict=True,
            ):
                rows[key].append(value)
            done = terminated or truncated
            obs = nxt
        n = len(rows["a"])
        records.append(
            EpisodeRecord(
                seed=index,
                instruction=env.instruction,
                instruction_tokens=obs["instruction"].astype(np.int64),
                states=np.array(rows["s"], np.float32),
                next_states=np.array(rows["n"], np.float32),
                actions=np.array(rows["a"], np.float32),
                rewards=np.array(rows["r"], np.float32),
                terminated=np.array(rows["t"]),
                truncated=np.array(rows["u"]),
                success=np.array(rows["x"]),
                wrong_contact=np.zeros(n, bool),
                hindsight=np.zeros(n, bool),
                hindsight_tokens=np.zeros((n, 4), np.int64),
            )
        )
    env.close()
    return records


def ours(agent: LcsacAgent, replay: EpisodeReplay, updates: int, batch: int) -> float:
    """Updates/s of the full agent update with replay sampling."""
    rng = np.random.default_rng(0)
    start = time.perf_counter()
    for _ in range(updates):
        agent.update(replay.sample(batch, rng))
    return updates / (time.perf_counter() - start)


def floor(agent: LcsacAgent, replay: EpisodeReplay, updates: int, batch: int) -> float:
    """Updates/s of a bare loop of the same simultaneous SAC maths on our networks and one fixed batch
    (the floor: no sampling, no normaliser, no target clipping, no statistics)."""
    b = replay.sample(batch, np.random.default_rng(1))
    s, n = agent.normaliser.normalise(b.state), agent.normaliser.normalise(b.next_state)
    g, a, r, d = Instructions(b.instruction), b.action, b.reward, b.terminated
    actor, critics, targets = agent.actor, agent.critics.members, agent.targets.members
    log_alpha = agent.log_alpha
    optimisers = (agent.critic_optimiser, agent.actor_optimiser, agent.alpha_optimiser)
    start = time.perf_counter()
    for step in range(updates):
        alpha = log_alpha.detach().exp()
        language, l0, l1, t0, t1 = encode_together(
            [
                actor.language,
                critics[0].language,
                critics[1].language,
                targets[0].language,
                targets[1].language,
            ],
            g,
        )
        with torch.no_grad():
            na, nlp = squashed_sample(*actor.distribution_from(n, language))
            q_next = agent.targets.from_language(n, na, [t0, t1]).min(dim=0).values - alpha * nlp
            y = r + 0.98 * (1 - d) * q_next
        pa, lp = squashed_sample(*actor.distribution_from(s, language))
        part0, part1 = critics[0].state_part(s, l0), critics[1].state_part(s, l1)
        q_pi = policy_value(critics, [part0, part1], pa)
        loss_q = F.mse_loss(critics[0].q_from(part0, a), y) + F.mse_loss(critics[1].q_from(part1, a), y)
        loss_pi = (alpha * lp - q_pi).mean()
        loss_alpha = -(log_alpha * (lp.detach() - 3.0)).mean()
        for optimiser in optimisers:
            optimiser.zero_grad()
        (loss_q + loss_pi + loss_alpha).backward()
        for optimiser in optimisers:
            optimiser.step()
        if step % 2 == 1:
            with torch.no_grad():
                for t, o in zip(targets.parameters(), critics.parameters(), strict=True):
                    t.mul_(0.95).add_(o, alpha=0.05)
    return updates / (time.perf_counter() - start)


def sb3_model(records: list[EpisodeRecord], batch: int):
    """An SB3 SAC on the flattened observation with our transitions in its replay buffer."""
    import gymnasium as gym
    from stable_baselines3 import SAC
    from stable_baselines3.common.logger import configure

    env = gym.wrappers.FlattenObservation(LanroEnv(mode="default"))
    model = SAC(
        "MlpPolicy",
        env,
        batch_size=batch,
        buffer_size=20_000,
        learning_starts=0,
        policy_kwargs={"net_arch": [256, 256]},
        device="cpu",
        seed=0,
    )
    model.set_logger(configure(folder=None, format_strings=[]))
    space = env.env.observation_space
    for record in records:
        # FlattenObservation one-hot encodes the instruction tokens (MultiDiscrete) before the state.
        obs = np.stack(
            [
                gym.spaces.flatten(space, {"instruction": record.instruction_tokens, "observation": s})
                for s in record.states
            ]
        )
        nxt = np.stack(
            [
                gym.spaces.flatten(space, {"instruction": record.instruction_tokens, "observation": s})
                for s in record.next_states
            ]
        )
        for t in range(record.length):
            model.replay_buffer.add(
                obs[t : t + 1],
                nxt[t : t + 1],
                record.actions[t : t + 1],
                record.rewards[t : t + 1],
                record.terminated[t : t + 1],
                [{}],
            )
    return model


def sb3(model, updates: int, batch: int) -> float:
    """Updates/s of SB3's ``train``."""
    start = time.perf_counter()
    model.train(gradient_steps=updates, batch_size=batch)
    return updates / (time.perf_counter() - start)


def with_busy_core(function, *args) -> float:
    """Run ``function`` while another process spins on one core."""
    with busy_core():
        return function(*args)


def main() -> None:
    """Run and print the comparison."""
    parser = argparse.ArgumentParser(
        description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter
    )
    parser.add_argument("--updates", type=int, default=10, help="updates per round and contender")
    parser.add_argument("--repeats", type=int, default=100, help="rounds")
    parser.add_argument("--batch", type=int, default=1024)
    args = parser.parse_args()
    torch.set_num_threads(1)
    records = rollouts(200)
    sizes = Sizes(observation=records[0].states.shape[1], action=3, vocabulary=9)
    replay = EpisodeReplay(20_000, sizes.observation, sizes.action)
    for record in records:
        replay.add(record)
    agent = LcsacAgent(sizes, SacConfig(batch_size=args.batch))
    agent.normaliser.update(replay.state[: len(replay)])
    floor_agent = LcsacAgent(sizes, SacConfig(batch_size=args.batch))
    floor_agent.normaliser.update(replay.state[: len(replay)])
    model = sb3_model(records, args.batch)
    for function in (
        lambda: ours(agent, replay, 5, args.batch),
        lambda: floor(floor_agent, replay, 5, args.batch),
        lambda: sb3(model, 5, args.batch),
    ):
        function()  # warm-up
    results = {"ours": [], "floor": [], "sb3": []}
    for _ in range(args.repeats):
        results["ours"].append(ours(agent, replay, args.updates, args.batch))
        results["floor"].append(floor(floor_agent, replay, args.updates, args.batch))
        results["sb3"].append(sb3(model, args.updates, args.batch))
    best = {k: max(v) for k, v in results.items()}
    # rounds alternate the three, so a per-round ratio compares runs seconds apart on a noisy machine
    versus_sb3 = np.array(results["ours"]) / np.array(results["sb3"])
    versus_floor = np.array(results["ours"]) / np.array(results["floor"])
    print(f"batch {args.batch}, 1 torch thread, {args.repeats} rounds of {args.updates} updates each")
    print("  best round (updates/s):")
    print(f"    ours (sampling included) {best['ours']:6.1f}")
    print(f"    floor (bare loop)        {best['floor']:6.1f}")
    print(f"    Stable-Baselines3 SAC    {best['sb3']:6.1f}")
    print(
        "  ratios: median of the rounds (95 % bootstrap interval; range), and best round against best round"
    )
    for name, ratios, target, peer in (
        ("ours / SB3  ", versus_sb3, 1.5, "sb3"),
        ("ours / floor", versus_floor, 0.9, "floor"),
    ):
        low, high = median_interval(ratios)
        print(
            f"    {name} = {np.median(ratios):.2f} ({low:.2f}-{high:.2f};"
            f" {ratios.min():.2f}-{ratios.max():.2f}), best-of {best['ours'] / best[peer]:.2f}"
            f" (target >= {target})"
        )
    one = with_busy_core(ours, agent, replay, args.updates, args.batch)
    torch.set_num_threads(2)
    two = with_busy_core(ours, agent, replay, max(3, args.updates // 10), args.batch)
    torch.set_num_threads(1)
    print(f"with one core busy: 1 thread {one:.1f} updates/s, 2 threads {two:.1f} updates/s")


if __name__ == "__main__":
    main()
