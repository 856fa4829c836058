"""The offline trainer: LCSAC updates on batches drawn from datasets, evaluated in the environment."""

from __future__ import annotations

import time
from collections.abc import Callable

import numpy as np
import torch

from lanro.agent.checkpoint import load_agent, save_agent
from lanro.agent.lcsac import LcsacAgent, Sizes
from lanro.agent.policy import AgentPolicy
from lanro.datasets.provenance import Environment
from lanro.datasets.reader import LanroDataset
from lanro.env import LanroEnv
from lanro.runtime.evaluation import evaluate
from lanro.runtime.run_dir import RunDirectory
from lanro.runtime.seeds import evaluation_seeds
from lanro.threads import torch_threads
from lanro.train.config import OfflineConfig
from lanro.train.dataset_source import DatasetSource


def eval_env(environment: Environment) -> LanroEnv:
    """The environment a dataset was collected in (the expert signal is irrelevant for evaluation)."""
    kwargs = {k: v for k, v in environment.env_kwargs.items() if k not in ("render_width", "render_height")}
    kwargs["hindsight_prob"] = 0.0
    return LanroEnv(**kwargs)


def train_offline(
    config: OfflineConfig,
    run: RunDirectory,
    resume: bool = False,
    on_update: Callable[[int, dict | None], None] | None = None,
    datasets: list[LanroDataset] | None = None,
    device: torch.device | None = None,
) -> dict:
    """Train (or continue training) and return the last metrics row. ``datasets`` are the opened
    ``config.datasets`` when the caller has them already (so they are read and verified once);
    ``device``: where the agent computes (default the CPU)."""
    source = DatasetSource(datasets or [LanroDataset(path) for path in config.datasets])
    environment = source.environment
    sizes = Sizes(
        observation=source.state.shape[1],
        action=source.action.shape[1],
        vocabulary=len(environment.vocabulary),
    )
    rng = np.random.default_rng([config.seed, 0x0FF])
    if resume:
        agent, _ = load_agent(run.agent_path, device or "cpu")
        progress = run.progress()
        rng.bit_generator.state = progress["sampler"]
        started_at = progress["updates"]
        run.truncate_metrics(started_at)
    else:
        agent = LcsacAgent(sizes, config.sac, seed=config.seed, device=device or "cpu")
        agent.normaliser.update(source.state)
        started_at = 0
    env = eval_env(environment)
    last: dict = {}
    clock = time.perf_counter()
    with torch_threads(config.threads):
        for update in range(started_at + 1, config.steps + 1):
            batch = source.sample(
                config.sac.batch_size, rng, config.relabel_ratio, clone_achieving=config.bc_on == "achieving"
            )
            losses = agent.update(batch)
            row = None
            if update % config.eval_every == 0 or update == config.steps:
                round_index = update // config.eval_every
                result = evaluate(
                    env,
                    AgentPolicy(agent.actor, agent.normaliser, True),
                    evaluation_seeds(config.eval_episodes, round_index),
                )
                row = {
                    "updates": update,
                    "env_steps": 0,
                    "transitions": len(source),
                    **result.as_dict(),
                    **losses,
                    "seconds": round(time.perf_counter() - clock, 1),
                }
                run.log(row)
                meta = {
                    "vocabulary": list(environment.vocabulary),
                    "mode": environment.mode,
                    "env_kwargs": environment.env_kwargs,
                }
                write = lambda directory, meta=meta: save_agent(agent, directory / "agent", meta)  # noqa: E731
                run.save_evaluated(
                    result.success_rate,
                    write,
                    {"updates": update, "env_steps": 0},
                    {"updates": update, "env_steps": 0, "sampler": rng.bit_generator.state},
                )
                last = row
            if on_update is not None:
                on_update(update, row)
    env.close()
    return last
