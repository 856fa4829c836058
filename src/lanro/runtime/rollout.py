"""Roll out one policy episode in a LANRO env and record it as an :class:`EpisodeRecord`."""

from __future__ import annotations

import numpy as np

from lanro.datasets.episode import EpisodeRecord
from lanro.env import LanroEnv
from lanro.env.language import INSTRUCTION_LENGTH
from lanro.env.policies import Policy

POLICY_SEED_OFFSET = 0x5EED  # the policy's generator is seeded apart from the env's


def rollout(env: LanroEnv, policy: Policy, seed: int, camera: str | None = None) -> EpisodeRecord:
    """Run one full episode from ``reset(seed=seed)``; with ``camera`` also keep a rendered frame per step.

    The policy is re-seeded from the episode seed, so the episode depends on ``seed`` alone.
    """
    obs, _ = env.reset(seed=seed)
    policy.reset(obs, seed=seed + POLICY_SEED_OFFSET)
    steps = env.max_episode_steps
    size = env.layout.size
    states = np.empty((steps + 1, size), dtype=np.float32)
    actions = np.empty((steps, env.action_space.shape[0]), dtype=np.float32)
    rewards = np.empty(steps, dtype=np.float32)
    flags = np.zeros((5, steps), dtype=bool)  # terminated, truncated, success, wrong contact, hindsight
    hindsight_tokens = np.zeros((steps, INSTRUCTION_LENGTH), dtype=np.int64)
    achieved = np.zeros(steps, dtype=np.uint8)
    wrong_objects = np.full(steps, -1, dtype=np.int8)
    frames = [] if camera else None
    hindsight_sentence = ""
    states[0] = obs["observation"]
    t = 0
    while True:
        if frames is not None:
            frames.append(env.render_frame())
        action = policy.act(obs)
        obs, reward, terminated, truncated, info = env.step(action)
        actions[t], rewards[t], states[t + 1] = action, reward, obs["observation"]
        flags[:4, t] = terminated, truncated, info["is_success"], info["wrong_object_contact"]
        achieved[t] = sum(1 << index for index in info["achieved_objects"])
        wrong_objects[t] = info["wrong_object"]
        if "hindsight_instruction" in info:
            flags[4, t] = True
            hindsight_tokens[t] = info["hindsight_instruction_tokens"]
            hindsight_sentence = info["hindsight_instruction"]
        t += 1
        if terminated or truncated:
            break
    return EpisodeRecord(
        seed=seed,
        instruction=env.instruction,
        instruction_tokens=obs["instruction"].copy(),
        states=states[:t].copy(),
        next_states=states[1 : t + 1].copy(),
        actions=actions[:t],
        rewards=rewards[:t],
        terminated=flags[0, :t],
        truncated=flags[1, :t],
        success=flags[2, :t],
        wrong_contact=flags[3, :t],
        hindsight=flags[4, :t],
        hindsight_tokens=hindsight_tokens[:t],
        hindsight_instruction=hindsight_sentence,
        images={camera: np.stack(frames)} if frames else {},
        achieved_objects=achieved[:t].copy(),
        wrong_objects=wrong_objects[:t].copy(),
    )
