"""Evaluation of a trained LCSAC policy in any mode whose words its vocabulary covers.

Deterministic actions, one episode per seed (seeds disjoint from training), success at the last step
(the paper's measure) with a Wilson 95 % interval, broken down per instruction and per object property,
plus mean return and the wrong-object contact rate.
"""

from __future__ import annotations

from collections import defaultdict
from pathlib import Path

import numpy as np
import torch

from lanro.agent.checkpoint import AgentCheckpointError, load_agent
from lanro.agent.policy import AgentPolicy, MappedPolicy, PolicySnapshot, VocabularyMapping
from lanro.env import LanroEnv
from lanro.env.modes import Mode
from lanro.eval.video import record_videos
from lanro.runtime.cluster import check_backend
from lanro.runtime.evaluation import EvalResult
from lanro.runtime.ray_workers import RayRolloutWorkers
from lanro.runtime.rollout import rollout
from lanro.runtime.run_dir import resolve_checkpoint
from lanro.runtime.seeds import policy_eval_seed
from lanro.runtime.workers import RolloutWorkers


def pooled_rollouts(
    agent,
    meta: dict,
    env_kwargs: dict,
    seeds: list[int],
    backend: str,
    address: str | None,
    workers: int | None,
) -> list:
    """Deterministic episodes of ``agent`` for ``seeds``, rolled out on Ray actors (``backend`` "ray")
    or on ``workers`` local processes, the env's instructions re-encoded into the policy's words."""
    vocabularies = (tuple(meta["vocabulary"]), Mode.parse(env_kwargs["mode"]))
    shapes = (env_kwargs, agent.sizes, agent.config.one_hot)
    if backend == "ray":
        pool = RayRolloutWorkers(workers, *shapes, address, vocabularies)
    else:
        pool = RolloutWorkers(workers, *shapes, vocabularies)
    with pool:
        snapshot = PolicySnapshot.of(agent.actor, agent.normaliser)
        return pool.run(snapshot, list(enumerate(seeds)), deterministic=True)


def evaluate_policy(
    checkpoint: str | Path,
    mode: str,
    episodes: int,
    num_objects: int = 2,
    seed: int = 0,
    videos: int = 0,
    video_dir: Path | None = None,
    backend: str = "local",
    address: str | None = None,
    workers: int | None = None,
    device: torch.device | str = "cpu",
) -> dict:
    """The JSON-ready report of ``episodes`` deterministic episodes (the policy computes on
    ``device``; its actions, and so the report, are the same up to floating point).

    ``backend`` "ray" rolls the episodes out on ``workers`` Ray actors at ``address`` (default one per
    cluster CPU), "local" on ``workers`` processes (default: this process); the episodes, and so the
    report, are the same.
    """
    check_backend(backend)
    if workers is not None:
        workers = min(workers, episodes)  # a worker more than the episodes would only cost memory
    path = resolve_checkpoint(checkpoint)
    agent, meta = load_agent(path, device)
    env_kwargs = {
        "mode": Mode.parse(mode).value,
        "num_objects": num_objects,
        "hindsight_prob": 0.0,
        "render_width": 320,
        "render_height": 240,
    }
    env = LanroEnv(**env_kwargs)
    video_paths: list[str] = []
    try:
        if env.layout.size != agent.sizes.observation:
            raise AgentCheckpointError(
                f"the policy expects {agent.sizes.observation} observation values, mode {mode} with "
                f"{num_objects} objects gives {env.layout.size}: use the trained mode and object count"
            )
        mapping = VocabularyMapping(env.language.vocabulary, meta["vocabulary"], env.language.mode)
        policy = MappedPolicy(AgentPolicy(agent.actor, agent.normaliser, deterministic=True), mapping)
        seeds = [policy_eval_seed(seed, index) for index in range(episodes)]
        if backend == "ray" or (workers is not None and workers > 1):
            records = pooled_rollouts(agent, meta, env_kwargs, seeds, backend, address, workers)
        else:
            records = [rollout(env, policy, value) for value in seeds]
        summary = EvalResult.of(records)
        rows = []
        for record in records:
            colour, shape = env.language.parse_object(record.instruction)
            rows.append((record.instruction, colour, shape, record.is_success))
        if videos:
            seeds = [policy_eval_seed(seed, index) for index in range(videos)]
            video_paths = [str(p) for p in record_videos(env, policy, seeds, video_dir or Path("videos"))]
    finally:
        env.close()

    def breakdown(column: int) -> dict:
        groups: dict[str, list[bool]] = defaultdict(list)
        for row in rows:
            groups[row[column]].append(row[3])
        return {key: {"episodes": len(v), "success": float(np.mean(v))} for key, v in sorted(groups.items())}

    return {
        "checkpoint": str(path),
        "fingerprint": meta["fingerprint"],
        "trained_mode": meta.get("mode"),
        "mode": Mode.parse(mode).value,
        "episodes": summary.episodes,
        "success_rate": summary.success_rate,
        "success_ci95": list(summary.success_interval()),
        "mean_return": summary.mean_return,
        "wrong_contact_rate": summary.wrong_contact_rate,
        "per_instruction": breakdown(0),
        "per_colour": breakdown(1),
        "per_shape": breakdown(2),
        "videos": video_paths,
    }
